"""Planner-synthesised expert data, torch-free: plan an instance, replay-verify it in the env,
write a Minari dataset (atomically, resumably, on local processes or Ray), and read it back
as per-vehicle transitions."""
