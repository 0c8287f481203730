"""``python -m sdrl.benchmark``: a checkpoint, a planner or a random policy scored on
instances it was not trained on (docs/benchmark.md).

======================= ===========================================================
module                  job
======================= ===========================================================
:mod:`.suites`          the instance groups of the built-in suites (held-out generated
                        layouts, the MovingAI warehouse map, fleet sizes, the paper's
                        scenarios), a layout file's group, a checkpoint's observation
                        options
:mod:`.metrics`         per-instance metrics from the env's step infos, means with 95%
                        bootstrap intervals, the cost ratio
:mod:`.methods`         a policy batched in the vector env, a planner replayed in the env,
                        the result object (``--json``)
:mod:`.report`          tables, CSV, the fleet-size plots, Rerun recordings (``--out``)
:mod:`.lifelong`        ``--task lifelong``: episodes played one at a time by a lifelong
                        planner or a policy (shielded or not), the throughput metrics,
                        the recorded traces
:mod:`.lifelong_report` the lifelong tables, fleet-size plots and recordings
:mod:`.cli`             the command line
======================= ===========================================================
"""
