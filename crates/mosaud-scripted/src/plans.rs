//! The demo plans of the original kitchen data (`kitchen-env.md` §13.3): 24 folders of teleop
//! demos, each an ordered 4-subtask plan, with the number of demos per folder.

use mosaud_env::KitchenTask::{self, *};

/// One demo folder: its name and ordered subtasks, and how many demos it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    pub folder: &'static str,
    pub tasks: [KitchenTask; 4],
    pub demos: usize,
}

impl Plan {
    /// The plan as stored per episode in dataset files: task names joined by commas.
    pub fn label(&self) -> String {
        self.tasks.iter().map(|t| t.name()).collect::<Vec<_>>().join(",")
    }
}

const fn p(folder: &'static str, tasks: [KitchenTask; 4], demos: usize) -> Plan {
    Plan { folder, tasks, demos }
}

/// The plan of kitchen-complete: microwave → kettle → light switch → slide cabinet.
pub const COMPLETE_PLAN: Plan =
    p("friday_microwave_kettle_switch_slide", [Microwave, Kettle, LightSwitch, SlideCabinet], 19);

/// Every folder of §13.3 (553 demos in all).
pub const DEMO_PLANS: [Plan; 24] = [
    p("friday_kettle_bottomknob_hinge_slide", [Kettle, BottomBurner, HingeCabinet, SlideCabinet], 26),
    p("friday_kettle_bottomknob_switch_slide", [Kettle, BottomBurner, LightSwitch, SlideCabinet], 27),
    p("friday_kettle_switch_hinge_slide", [Kettle, LightSwitch, HingeCabinet, SlideCabinet], 20),
    p("friday_kettle_topknob_bottomknob_slide", [Kettle, TopBurner, BottomBurner, SlideCabinet], 24),
    p("friday_kettle_topknob_switch_slide", [Kettle, TopBurner, LightSwitch, SlideCabinet], 19),
    p("friday_microwave_bottomknob_switch_slide", [Microwave, BottomBurner, LightSwitch, SlideCabinet], 28),
    p("friday_microwave_kettle_bottomknob_hinge", [Microwave, Kettle, BottomBurner, HingeCabinet], 20),
    p("friday_microwave_kettle_bottomknob_slide", [Microwave, Kettle, BottomBurner, SlideCabinet], 29),
    p("friday_microwave_kettle_hinge_slide", [Microwave, Kettle, HingeCabinet, SlideCabinet], 24),
    COMPLETE_PLAN,
    p("friday_microwave_kettle_topknob_hinge", [Microwave, Kettle, TopBurner, HingeCabinet], 20),
    p("friday_microwave_kettle_topknob_switch", [Microwave, Kettle, TopBurner, LightSwitch], 22),
    p("friday_microwave_topknob_bottomknob_hinge", [Microwave, TopBurner, BottomBurner, HingeCabinet], 30),
    p("friday_microwave_topknob_bottomknob_slide", [Microwave, TopBurner, BottomBurner, SlideCabinet], 21),
    p("friday_topknob_bottomknob_switch_slide", [TopBurner, BottomBurner, LightSwitch, SlideCabinet], 27),
    p("friday_topknob_bottomknob_hinge_slide", [TopBurner, BottomBurner, HingeCabinet, SlideCabinet], 31),
    p("postcorl_kettle_bottomknob_switch_hinge", [Kettle, BottomBurner, LightSwitch, HingeCabinet], 22),
    p("postcorl_kettle_topknob_bottomknob_hinge", [Kettle, TopBurner, BottomBurner, HingeCabinet], 20),
    p("postcorl_kettle_topknob_bottomknob_switch", [Kettle, TopBurner, BottomBurner, LightSwitch], 20),
    p("postcorl_microwave_bottomknob_switch_slide", [Microwave, BottomBurner, LightSwitch, SlideCabinet], 20),
    p("postcorl_microwave_kettle_switch_hinge", [Microwave, Kettle, LightSwitch, HingeCabinet], 20),
    p("postcorl_microwave_switch_hinge_slide", [Microwave, LightSwitch, HingeCabinet, SlideCabinet], 21),
    p("postcorl_microwave_topknob_bottomknob_switch", [Microwave, TopBurner, BottomBurner, LightSwitch], 22),
    p("postcorl_microwave_topknob_switch_hinge", [Microwave, TopBurner, LightSwitch, HingeCabinet], 21),
];

/// Episodes per plan for `total` episodes, proportional to the folder sizes (largest
/// remainders get the leftovers, so the counts add up to `total`).
pub fn allocate(plans: &[Plan], total: usize) -> Vec<usize> {
    let demos: usize = plans.iter().map(|p| p.demos).sum();
    let exact: Vec<f64> = plans.iter().map(|p| p.demos as f64 * total as f64 / demos as f64).collect();
    let mut counts: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
    let mut order: Vec<usize> = (0..plans.len()).collect();
    order.sort_by(|&a, &b| (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())).then(a.cmp(&b)));
    let short = total - counts.iter().sum::<usize>();
    for &i in order.iter().take(short) {
        counts[i] += 1;
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_env::TaskSetName;

    #[test]
    fn folders_match_the_doc_and_allocation_adds_up() {
        assert_eq!(DEMO_PLANS.iter().map(|p| p.demos).sum::<usize>(), 553);
        assert!(DEMO_PLANS.iter().all(|p| {
            let mut t = p.tasks.to_vec();
            t.dedup();
            t.len() == 4
        }));
        let c = allocate(&DEMO_PLANS, 613);
        assert_eq!(c.iter().sum::<usize>(), 613);
        assert_eq!(c[9], 21); // 19 · 613 / 553 = 21.06
        // No folder plans all four mixed targets (the original mixed has no such demo).
        let mixed = TaskSetName::Mixed.tasks();
        assert!(DEMO_PLANS.iter().all(|p| !mixed.iter().all(|t| p.tasks.contains(t))));
        assert_eq!(COMPLETE_PLAN.label(), "microwave,kettle,light switch,slide cabinet");
    }
}
