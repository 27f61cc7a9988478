"""The README's parameter table matches the node's declared parameters (so it cannot drift)."""
import re

from conftest import PKG_ROOT


def test_readme_parameter_table_matches_the_node():
    from sim_bridge.node import PARAMETERS
    text = (PKG_ROOT / "README.md").read_text()
    section = text.split("## Parameters", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"\| `(\w+)` \| ([^|]+) \| ([^|]+) \|", line)
        if m:
            rows[m.group(1)] = (m.group(2).strip(), m.group(3).strip())
    assert set(rows) == set(PARAMETERS)
    for name, (default, _, _) in PARAMETERS.items():
        typ, doc_default = rows[name]
        if default == "":
            assert doc_default == "(required)", name
            continue
        expected = {bool: "bool", int: "int", float: "double", str: "string", list: "double["}[type(default)]
        assert typ.startswith(expected), (name, typ)
        assert doc_default == str(default), (name, doc_default, default)
