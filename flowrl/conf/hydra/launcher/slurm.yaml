# One SLURM job per run through Hydra's submitit launcher, sized for a 20M-frame flowrl-train run:
#   flowrl-train -m experiment=fig5_dynamic hydra/launcher=slurm hydra.launcher.partition=<partition>
# A run is one process (8 batched envs, 1 torch thread, rendering in its own threads): 2 cores; 8 GB leaves room
# over the 3.9 GB peak measured for Catcher3d with the image stack (1024-frame rollouts of 12-channel floats).
# On a GPU partition add `device=cuda hydra.launcher.gpus_per_node=1` (the env and its rendering stay on the CPU
# unless MUJOCO_GL=egl finds the GPU's EGL). A job killed at its time limit is requeued up to max_num_timeout times;
# the experiments set resume=true, so the requeued job continues from the run's last checkpoint.
defaults:
  - submitit_slurm

timeout_min: 2880          # 48 h: a CPU run of Figs. 3, 5, 6, S4 takes 1-5 days at our rates (docs/experiments.md)
cpus_per_task: 2
mem_gb: 8
gpus_per_node: null
max_num_timeout: 30        # requeues after a timeout, each resuming from checkpoint.pt (enough for 60 days)
array_parallelism: 256     # runs at once
setup:                     # before srun: headless rendering (the launching shell's MUJOCO_GL if set)
  - export MUJOCO_GL=${oc.env:MUJOCO_GL,egl}
