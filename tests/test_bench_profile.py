"""The bench's cost profile: CPU seconds per interaction, per stage and per operation, from what
every record keeps (egomine.timing)."""

from __future__ import annotations

from egomine.bench.accuracy import cost_profile


def test_the_cost_profile_sums_stages_and_says_what_no_operation_counted():
    per = {"precontact": {"cpu": 0.4, "features": 0.2, "segmentation": 0.1},
           "quality": {"cpu": 0.2, "segmentation": 0.15}}
    text = cost_profile({"configs": {"default": {"cpu_per_stage": per}}})
    assert "(summed over stages: 0.600)" in text
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in text.splitlines() if line.startswith("| `") or line.startswith("| **")}
    # columns: cpu, features, segmentation, other
    assert rows["`precontact`"] == ["0.400", "0.200", "0.100", "0.100"]
    assert rows["`quality`"] == ["0.200", "0.000", "0.150", "0.050"]
    assert rows["**all**"] == ["0.600", "0.200", "0.250", "0.150"]
    assert cost_profile({"configs": {"default": {}}}) == ""


def test_the_tool_table_counts_right_samples_per_tool():
    from egomine.bench.accuracy import tool_table

    def row(noun, g, f, inside):
        return {"noun": noun, "graspable_iou": g, "functional_iou": f, "grasp_inside": inside,
                "right": min(g, f) >= 0.5}

    text = tool_table("default", [row("fork", 0.9, 0.2, 1.0), row("fork", 0.8, 0.7, 0.5), row("cup", 0.6, 0.9, 1.0)])
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in text.splitlines() if line.startswith("| ") and not line.startswith("| tool")}
    assert rows["fork"] == ["2", "50", "0.85", "0.45", "75"]  # one of two right (the tines lost in the other)
    assert rows["cup"] == ["1", "100", "0.60", "0.90", "100"]
    assert tool_table("default", []) == ""
