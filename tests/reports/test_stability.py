import math

import pandas as pd

from urbanexp.reports.stability import stability_index, stability_table


def test_the_stability_index_is_perturbed_over_clean_performance():
    assert stability_index([1, 0, 1, 1], [1, 1, 1, 1]) == 0.75
    assert math.isnan(stability_index([1], [0, 0])) and math.isnan(stability_index([], [1]))


def test_the_stability_table_has_one_row_per_agent_and_a_column_per_perturbation():
    records = pd.DataFrame(
        {
            "agent": ["a"] * 4 + ["b"] * 4,
            "stage": ["evaluate", "evaluate", "transfer", "grid"] * 2,
            "noise_level": [0, 0, 0, 3] * 2,
            "success": [1, 1, 0.5, 1, 1, 0, 0, 0],
        }
    )
    clean = records["stage"] == "evaluate"
    table = stability_table(
        records, clean, {"transfer": records["stage"] == "transfer", "noise": records["noise_level"] > 0}
    )
    assert table.loc["a", "transfer"] == 0.5 and table.loc["a", "noise"] == 1.0
    assert table.loc["b", "transfer"] == 0.0 and list(table.columns) == ["transfer", "noise"]
