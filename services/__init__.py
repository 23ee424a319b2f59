"""What serves the three commands (train.py, evaluate.py, figures.py): the rooms between
them and the paper's pieces (algos/, envs/, planner/, robot/), which never import these.

    numerics         how torch, MKL and numpy compute: portable or native (first of all)
    cli              the commands' shared layer: bad input as one line, Ctrl-C, env ids
    folder_contract  the command-line side of a run folder: its files, the lock, checks
    launch           one run into its locked folder; several in worker processes
    cluster          runs as Ray tasks (optional: ray)
    policies         a run's or a policy file's policy, loaded and checked; rollouts
    plots            the paper's figures from plain data
    video            frames to GIF or MP4
    summary          a run's columns, and runs grouped by algorithm or setting
    stats            statistics over seeds: intervals, P(X > Y), exact tests, Holm
    claims           the paper's claims as the plan's primary family of tests
    peer             ours against Stable-Baselines3: the plan's secondary family

docs/architecture.md draws the rooms and what each may import.
"""
