"""Task evaluation in MuJoCo: trials of a tree on seeded scenes (`trials`), judged from the simulator's
ground truth (`judges`), and the `eval` command (`cli`, which imports neither until it runs, so that
starting the command line stays light)."""
