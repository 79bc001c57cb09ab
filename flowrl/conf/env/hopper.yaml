# make_env("hopper", ...); kwargs are the task's keyword arguments.
name: hopper
frame_gap: 3           # the code's previous frame (a history of 4); the paper's value is 1 (frame_gap=1)
kwargs: {}
