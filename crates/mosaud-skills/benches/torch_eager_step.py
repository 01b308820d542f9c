"""Baseline for `mosaud skills bench`: the same VAE training step in torch eager (torch 2.15).

Run: `$MOSAUD_VENV/bin/python crates/mosaud-skills/benches/torch_eager_step.py [threads]`.
Same shapes and ops as the Rust step (torch's native nn.GRU, torch.optim.Adam), batch 256,
H = 4; prints the median and the minimum of 10 timed steps after 3 warm-up steps.
"""
import torch, time, sys
torch.set_num_threads(int(sys.argv[1]) if len(sys.argv)>1 else 2)
B,T,S,A,Z=256,4,30,9,8
obs_mlp=torch.nn.Sequential(torch.nn.Linear(S,256),torch.nn.ReLU(),torch.nn.Linear(256,256),torch.nn.ReLU())
gru=torch.nn.GRU(265,256,num_layers=2,bidirectional=True,batch_first=True)
proj=torch.nn.Linear(2048,16)
prior=torch.nn.Sequential(torch.nn.Linear(S,256),torch.nn.ReLU(),torch.nn.Linear(256,256),torch.nn.ReLU(),torch.nn.Linear(256,16))
dec=torch.nn.Sequential(torch.nn.Linear(S+Z,256),torch.nn.ReLU(),torch.nn.Linear(256,256),torch.nn.ReLU(),torch.nn.Linear(256,18))
params=[p for m in [obs_mlp,gru,proj,prior,dec] for p in m.parameters()]
opt=torch.optim.Adam(params,lr=3e-4)
obs=torch.randn(B,T,S); act=torch.rand(B,T,A)*2-1
def step():
    x=torch.cat([obs_mlp(obs),act],2)
    o,_=gru(x); out=proj(o.reshape(B,-1)); m,lv=out[:,:Z],out[:,Z:]*0.5
    z=m+lv.exp()*torch.randn_like(m)
    d=dec(torch.cat([obs,z[:,None].expand(B,T,Z)],2)); dm,dl=d[...,:9],d[...,9:].clamp(-20,2)
    nll=(0.5*((act-dm)/dl.exp())**2+dl).sum(-1).mean()
    p=prior(obs[:,0]); pm,pl=p[:,:Z],p[:,Z:].clamp(-20,2)
    kl=(pl-lv+((2*lv).exp()+(m-pm)**2)/(2*(2*pl).exp())-0.5).sum(-1).mean()
    loss=nll+0.1*kl
    opt.zero_grad(); loss.backward(); opt.step()
for _ in range(3): step()
ts=[]
for _ in range(10):
    t=time.time(); step(); ts.append(time.time()-t)
ts.sort(); print(f"torch eager: min {ts[0]*1e3:.1f} / median {ts[5]*1e3:.1f} ms/step")
