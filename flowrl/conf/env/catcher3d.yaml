# make_env("catcher3d", ...); kwargs are the task's keyword arguments.
name: catcher3d
frame_gap: 1           # the 3D tasks' previous frame is always t-1
kwargs: {}
