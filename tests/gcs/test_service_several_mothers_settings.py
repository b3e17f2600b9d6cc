"""Several mothers in the settings (RECOVERY_MOTHER_SYSTEM_IDS) and in the link's telemetry roles."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from gcs.services.fleet_link import ROLE_MOTHER, ROLE_UAV, VehicleLink
from links.telemetry import ROLE_OTHER, RoleConfig
from tests.gcs.service_helpers import settings_for


def test_one_mother_by_default_and_by_the_old_variable(tmp_path):
    assert settings_for(tmp_path).mother_system_id_list == (250,)
    settings = settings_for(tmp_path, mother_system_id=42)
    assert settings.mother_system_id_list == (42,) and settings.mother_system_id == 42


def test_the_list_names_every_mother_and_the_first_is_the_one_mother(tmp_path):
    settings = settings_for(tmp_path, mother_system_ids=" 251, 250 ,252")
    assert settings.mother_system_id_list == (251, 250, 252)
    assert settings.mother_system_id == 251  # what code for one mother (GET /mother/route) reads


def test_both_variables_must_agree(tmp_path):
    assert settings_for(tmp_path, mother_system_id=250, mother_system_ids="250,251").mother_system_id == 250
    with pytest.raises(ValidationError, match="RECOVERY_MOTHER_SYSTEM_ID .251. and RECOVERY_MOTHER_SYSTEM_IDS"):
        settings_for(tmp_path, mother_system_id=251, mother_system_ids="250,251")


def test_both_from_the_environment_disagreeing_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("RECOVERY_MOTHER_SYSTEM_ID", "7")
    monkeypatch.setenv("RECOVERY_MOTHER_SYSTEM_IDS", "250,251")
    with pytest.raises(ValidationError, match="disagree"):
        settings_for(tmp_path)
    monkeypatch.setenv("RECOVERY_MOTHER_SYSTEM_ID", "250")
    assert settings_for(tmp_path).mother_system_id_list == (250, 251)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("250,x", "comma-separated integers"),
        ("250,256", "1..255"),
        ("0", "1..255"),
        ("250,251,250", r"\[250\] more than once"),
    ],
)
def test_bad_lists_are_refused_naming_the_variable(tmp_path, text, message):
    with pytest.raises(ValidationError, match=message) as raised:
        settings_for(tmp_path, mother_system_ids=text)
    assert "RECOVERY_MOTHER_SYSTEM_IDS" in str(raised.value)


def test_an_id_cannot_be_both_a_mother_and_a_uav(tmp_path):
    with pytest.raises(ValidationError, match=r"\[251\] are both a mother's and a UAV's"):
        settings_for(tmp_path, mother_system_ids="250,251", uav_system_ids="1,2,251")


def test_role_config_knows_every_mother():
    roles = RoleConfig(250, frozenset({1, 2}), only_configured_ids=True, other_mother_system_ids=frozenset({251}))
    assert [roles.role_of(sid) for sid in (250, 251, 1, 9)] == [ROLE_MOTHER, ROLE_MOTHER, ROLE_UAV, ROLE_OTHER]
    assert roles.admits(251) and roles.admits(2) and not roles.admits(252)
    assert RoleConfig(250).mother_system_ids == {250} and RoleConfig().mother_system_ids == frozenset()


def test_the_link_hears_every_configured_mother(tmp_path):
    link = VehicleLink(settings_for(tmp_path, mother_system_ids="250,251", uav_system_ids="1,2"))
    assert link.mother_system_ids == (250, 251) and link.mother_system_id == 250
    assert link.allowed_system_ids == {1, 2, 250, 251}
    roles = link._registry.roles
    assert roles.role_of(251) == ROLE_MOTHER and roles.role_of(250) == ROLE_MOTHER and roles.role_of(1) == ROLE_UAV
