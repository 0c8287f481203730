"""sdrl.compare's summary gives the IQM of the completion over seeds beside the means."""

from __future__ import annotations

import json
from pathlib import Path

from sdrl.compare import CompareConfig, write_summary


def test_the_summary_has_the_completion_iqm_over_seeds(tmp_path: Path) -> None:
    config = CompareConfig(scenario="dynamic", algos=("ppo", "sac"), seeds=5, out=tmp_path)
    completions = {"ppo": (0.0, 0.5, 0.6, 0.7, 1.0), "sac": (0.4,) * 5}
    for algo, values in completions.items():
        for seed, completion in enumerate(values, 1):
            run = config.run_dir(algo, seed)
            run.mkdir(parents=True)
            (run / "summary.json").write_text(json.dumps({
                "label": algo, "return": 1.0, "steps": 10.0, "completion_rate": completion,
                "collisions_per_episode": 0.0, "optimality_gap": None}))
    lines = write_summary(config).read_text().splitlines()
    header = [c.strip() for c in lines[4].strip("|").split("|")]
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.strip("|").split("|")]
            for line in lines[6:]}
    column = header.index("completion IQM [95% CI]")
    # the mean is 0.56; the IQM drops 0 and 1 and averages the middle three
    assert rows["ppo"][header.index("completion rate")].startswith("0.56 ± ")
    assert rows["ppo"][column].startswith("0.60 ["), rows["ppo"]
    assert rows["sac"][column] == "0.40 [0.40, 0.40]"  # equal seeds: zero width
    assert "interquartile mean" in lines[2]
