import re
from pathlib import Path

import pytest

from urbanexp.platform.records import CONTEXT_COLUMNS, ENV_CONTEXT_COLUMNS, METRIC_UNITS, env_context

DOCS = Path(__file__).resolve().parents[2] / "docs" / "records.md"


def test_the_env_context_is_keyed_and_typed_by_the_schema():
    values = {k: 1 for k in ENV_CONTEXT_COLUMNS}
    context = env_context(**values)
    assert list(context) == list(ENV_CONTEXT_COLUMNS)
    assert isinstance(context["town"], str) and isinstance(context["lane_km"], float)
    with pytest.raises(TypeError, match=r"missing \['duration'\]"):
        env_context(**{k: v for k, v in values.items() if k != "duration"})
    with pytest.raises(TypeError, match=r"unknown \['lanes'\]"):
        env_context(**values, lanes=2)


def test_docs_list_every_column_with_its_dtype():
    records = DOCS.read_text().split("## Demonstrations")[0]  # the episode records' tables, not the datasets'
    rows = dict(re.findall(r"^\| (\w+) \| ([^|]+?) \|", records, flags=re.M))
    for name, (dtype, _) in CONTEXT_COLUMNS.items():
        assert rows.get(name) == dtype, name
    assert set(METRIC_UNITS) <= set(rows)
