"""load_mapping's parse cache (issue 19, warm set-up): keyed by the file's text, so a study
worker parses its car file once, an edited file is read anew, a copy handed out can be
changed without touching the next one, and a malformed file still fails with its line."""
from __future__ import annotations

import pytest

from lmp2drake.core import config
from lmp2drake.core.errors import InputError


def test_cache_follows_the_text_and_hands_out_copies(tmp_path):
    p = tmp_path / "car.yaml"
    p.write_text("front:\n  spring_N_per_mm: 115.0\n  tags: [a, b]\n")
    first = config.load_mapping(p)
    first["front"]["spring_N_per_mm"] = -1.0
    first["front"]["tags"].append("c")
    again = config.load_mapping(p)
    assert again == {"front": {"spring_N_per_mm": 115.0, "tags": ["a", "b"]}}
    p.write_text("front:\n  spring_N_per_mm: 69.0\n")       # the file edited between runs
    assert config.load_mapping(p) == {"front": {"spring_N_per_mm": 69.0}}
    p.write_text("front:\n  spring_N_per_mm: 1\n  spring_N_per_mm: 2\n")
    with pytest.raises(InputError, match=r"car\.yaml:3: .*duplicate key 'spring_N_per_mm'"):
        config.load_mapping(p)
