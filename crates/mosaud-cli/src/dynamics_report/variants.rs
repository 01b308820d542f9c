//! Which models the report reads (`--checkpoint LABEL=PATH`): an offline dynamics checkpoint
//! or an online MoSAUD run's newest checkpoint, each tied to the skills in use.

use super::*;

pub(super) enum Source {
    Offline(PathBuf),
    /// An online run's checkpoint folder.
    Online(PathBuf),
}

pub(super) fn classify(path: &Path) -> Result<Source> {
    let fix = "give a dynamics pretrain folder (`<pretrain.out_dir>/dynamics`, from `mosaud dynamics pretrain`) or an online MoSAUD run folder (`<online.out_dir>`, from `mosaud train`)";
    if !path.exists() {
        bail!("--checkpoint {}: no such file or folder; {fix}", path.display());
    }
    let dir = if path.is_file() { path.parent().unwrap_or(Path::new(".")) } else { path };
    if dir.join(mosaud_dynamics::checkpoint::META_FILE).is_file() {
        return Ok(Source::Offline(dir.to_path_buf()));
    }
    for ck in [dir.join(mosaud_online::train::CHECKPOINT_DIR), dir.to_path_buf()] {
        if ck.join(META_FILE).is_file() {
            return Ok(Source::Online(ck));
        }
    }
    bail!("--checkpoint {}: holds neither `dynamics.json` nor `checkpoint/{META_FILE}`; {fix}", path.display())
}

pub(super) struct Variant {
    pub(super) label: String,
    pub(super) model: ResidualDynamics,
    pub(super) origin: String,
    /// The split its offline pretraining used (offline checkpoints only).
    pub(super) split: Option<OfflinePretrainConfig>,
}

pub(super) fn short(fp: &str) -> &str {
    fp.get(..12).unwrap_or(fp)
}

pub(super) fn load_online(ck: &Path, fingerprint: &str) -> Result<(ResidualDynamics, String)> {
    let path = ck.join(META_FILE);
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let meta: RunMeta = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not an online checkpoint this build reads", path.display()))?;
    if meta.format != FORMAT {
        bail!("{}: format `{}`, this build reads `{FORMAT}`", path.display(), meta.format);
    }
    let Some(dynamics) = meta.planning.as_ref().and_then(|p| p.get("dynamics")) else {
        bail!(
            "{}: a SUPE run (`online.planner = \"none\"`) has no dynamics model; give a MoSAUD run (`online.planner = \"cem\"`)",
            path.display()
        );
    };
    let cfg: DynamicsConfig = serde_json::from_value(dynamics.clone())
        .with_context(|| format!("{}: reading its `[dynamics]` settings", path.display()))?;
    let found = &meta.provenance.skills_weights_sha256;
    if found != fingerprint {
        bail!(
            "{}: the run was trained with skill checkpoint {}, but the config's skills are {}; give the config (or `--set pretrain.out_dir=…`) the run was trained with",
            path.display(),
            short(found),
            short(fingerprint)
        );
    }
    let state = ck.join(&meta.state_file);
    if sha256_file(&state)? != meta.state_sha256 {
        bail!("{}: content does not match the SHA-256 in {} (truncated or replaced)", state.display(), path.display());
    }
    let mut model = ResidualDynamics::new(&cfg, Device::Cpu)?;
    StateReader::open(&state)?.scoped("dynamics.", |r| model.load_state(r))?;
    let run = ck.parent().unwrap_or(ck).display();
    let (off, on) = (cfg.offline, cfg.online);
    Ok((model, format!("{run}: online run at env step {} (dynamics.offline = {off}, online = {on})", meta.env_step)))
}

/// The models named by `--checkpoint` as `(label, path, kind)`, checked before any data is
/// read; default: the config's offline checkpoint, labelled `offline`.
pub(super) fn sources(args: &ReportArgs, default_dir: &Path) -> Result<Vec<(String, PathBuf, Source)>> {
    if args.checkpoints.is_empty() {
        if !default_dir.join(mosaud_dynamics::checkpoint::META_FILE).is_file() {
            bail!(
                "no --checkpoint given and no offline dynamics checkpoint in {} (the config's `<pretrain.out_dir>/dynamics`): run `mosaud dynamics pretrain` with this config first, or name models with --checkpoint LABEL=PATH",
                default_dir.display()
            );
        }
        return Ok(vec![("offline".into(), default_dir.to_path_buf(), Source::Offline(default_dir.to_path_buf()))]);
    }
    let mut out: Vec<(String, PathBuf, Source)> = Vec::new();
    for given in &args.checkpoints {
        let (label, path) = match given.split_once('=') {
            Some((l, p)) if !l.is_empty() && !p.is_empty() => (l.to_string(), PathBuf::from(p)),
            _ => (String::new(), PathBuf::from(given)),
        };
        let source = classify(&path)?;
        let label = match (&source, label.is_empty()) {
            (_, false) => label,
            (Source::Offline(_), true) => "offline".into(),
            (Source::Online(ck), true) => {
                ck.parent().and_then(|p| p.file_name()).map_or("online".into(), |n| n.to_string_lossy().into())
            }
        };
        if out.iter().any(|v| v.0 == label) {
            bail!("--checkpoint: the label `{label}` is given twice");
        }
        out.push((label, path, source));
    }
    Ok(out)
}

/// Loads each model, tied to the skills in use (fingerprint, dimensions).
pub(super) fn load_variants(
    sources: Vec<(String, PathBuf, Source)>,
    prepared: &PreparedSkills,
) -> Result<Vec<Variant>> {
    let (fp, vae) = (&prepared.provenance.skills_weights_sha256, &prepared.vae);
    let mut out = Vec::new();
    for (label, path, source) in sources {
        let at = || format!("--checkpoint {label}={}", path.display());
        let (model, origin, split) = match &source {
            Source::Offline(dir) => {
                let (m, meta) = load_checkpoint(dir, fp, Device::Cpu).with_context(at)?;
                let origin = format!("{}: offline pretraining, best step {}", dir.display(), meta.best_step);
                (m, origin, Some(meta.config.pretrain.clone()))
            }
            Source::Online(ck) => {
                let (m, origin) = load_online(ck, fp).with_context(at)?;
                (m, origin, None)
            }
        };
        let c = model.config();
        if c.obs_dim != vae.observation_dim() || c.skill_dim != vae.skill_dim() {
            let (s, z) = (vae.observation_dim(), vae.skill_dim());
            bail!("{}: D maps {}-d states and {}-d skills, the skill model {s} and {z}", at(), c.obs_dim, c.skill_dim);
        }
        out.push(Variant { label, model, origin, split });
    }
    Ok(out)
}
