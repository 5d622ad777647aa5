"""Experiments: runs, teacher training, comparisons, transfer, ask/tell sessions and the other
protocols behind the commands. Each module is imported on its own (nothing here imports them),
so a command loads only what it runs."""
