# make_env("walker", ...); kwargs are the task's keyword arguments.
name: walker
frame_gap: 3           # the code's previous frame (a history of 4); the paper's value is 4 (frame_gap=4)
kwargs: {}
