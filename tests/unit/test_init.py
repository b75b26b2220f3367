"""`drapesim init`: a commented template that reads back as the built-in reference case
and names every key of the configuration."""

from __future__ import annotations

import tomllib

from pydantic import BaseModel
from typer.testing import CliRunner

from drapesim.cli import app
from drapesim.config import FormConfig


def test_the_template_is_the_reference_case_with_every_key_named(tmp_path):
    target = tmp_path / "case.toml"
    result = CliRunner().invoke(app, ["init", "hemisphere", str(target)])
    assert result.exit_code == 0, result.output
    text = target.read_text()
    config = FormConfig.model_validate(tomllib.loads(text))
    # the material written out by name is the built-in default's
    assert config.material.name == "fcim359"
    assert config.model_copy(update={"material": FormConfig().material}) == FormConfig()
    for section in FormConfig.model_fields:
        model = getattr(FormConfig(), section)
        if isinstance(model, BaseModel):
            assert f"[{section}]" in text
            for name in type(model).model_fields:
                assert f"{name} = " in text, (section, name)
    assert "[[tool]]" in text  # the shaped punch, as a commented example


def test_init_does_not_overwrite_unless_asked(tmp_path):
    target = tmp_path / "case.toml"
    target.write_text("# mine\n")
    result = CliRunner().invoke(app, ["init", "hemisphere", str(target)])
    assert result.exit_code == 2 and "exists already" in result.stderr
    assert target.read_text() == "# mine\n"
    result = CliRunner().invoke(app, ["init", "hemisphere", str(target), "--overwrite"])
    assert result.exit_code == 0 and "[mesh]" in target.read_text()
    result = CliRunner().invoke(app, ["init", "hemisphere", str(tmp_path / "case.txt")])
    assert result.exit_code == 2 and ".toml" in result.stderr
