"""plot-sweep labels its variants by the keys that vary, not by settings held fixed."""

from drapesim.sweep import split_varied_keys


def _row(size: str, time_ms: str, damping: str) -> dict:
    return {"mesh.element_size_mm": size, "process.punch_time_ms": time_ms,
            "numerics.flange_damping_per_s": damping, "run_folder": f"element_size_mm-{size}",
            "status": "ok", "ran_in_this_sweep": "yes", "wall_s": "12.5",
            "max_positive_shear_deg_50mm": "20.1"}


def test_settings_pinned_by_a_single_value_are_held_not_varied():
    # the mesh study at the settings of an earlier day: three --vary keys, two pinned
    rows = [_row(s, "140", "0") for s in ("20", "10", "5")]
    varied, held = split_varied_keys(rows)
    assert varied == ["mesh.element_size_mm"]
    assert held == {"process.punch_time_ms": "140", "numerics.flange_damping_per_s": "0"}


def test_every_varying_key_is_kept_in_column_order():
    rows = [_row("20", "140", "0"), _row("20", "250", "1000"), _row("10", "140", "0")]
    varied, held = split_varied_keys(rows)
    assert varied == ["mesh.element_size_mm", "process.punch_time_ms",
                      "numerics.flange_damping_per_s"]
    assert held == {}


def test_a_single_variant_keeps_all_its_keys_as_its_label():
    varied, held = split_varied_keys([_row("10", "140", "0")])
    assert varied == ["mesh.element_size_mm", "process.punch_time_ms",
                      "numerics.flange_damping_per_s"]
    assert held == {}
