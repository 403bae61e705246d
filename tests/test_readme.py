"""The README's key table is the one the code declares (regenerate with `gyrorod keys`)."""

from pathlib import Path

from runs.scene import key_table

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_key_table_is_current():
    text = README.read_text()
    start, end = "<!-- keys:start -->", "<!-- keys:end -->"
    assert start in text and end in text
    table = text.split(start)[1].split(end)[0]
    for key, unit, default, allowed, meaning in key_table():
        row = (
            "| "
            + " | ".join(x.replace("|", "\\|") for x in (key, unit, default, allowed, meaning))
            + " |"
        )
        assert row in table, f"README key table is stale for {key}: run `gyrorod keys`"
    assert table.count("\n| ") - 1 == len(key_table())
