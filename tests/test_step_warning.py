"""The warning that a system structure names no step is said only when the user gave
none (issue 26, item 5): an OSP structure without <BaseStepSize> takes --step quietly,
as an SSD without osp:FixedStepAlgorithm does (tests/test_ssp_forms.py)."""
import logging

from test_osp import built_structure

from orchestrator.formation.load import load_network


def _without_step(tmp_path):
    xml = built_structure(tmp_path)
    xml.write_text(xml.read_text().replace("<BaseStepSize>0.1</BaseStepSize>", ""))
    return xml


def test_an_osp_structure_without_a_step_takes_the_users_step_without_a_warning(
        tmp_path, caplog):
    xml = _without_step(tmp_path)
    with caplog.at_level(logging.WARNING):
        net = load_network(str(xml), step=0.05)
    assert net.experiment.step == 0.05
    assert "BaseStepSize" not in caplog.text


def test_an_osp_structure_without_a_step_says_so_when_no_step_is_given(tmp_path, caplog):
    xml = _without_step(tmp_path)
    with caplog.at_level(logging.WARNING):
        load_network(str(xml))
    assert "no <BaseStepSize>" in caplog.text and "--step" in caplog.text
