"""The two evaluation protocols and their lookup."""

import pytest

from mjsocial.metrics import PROTOCOLS, Protocol, get_protocol


def test_numbers():
    robosense, falcon = get_protocol("robosense"), get_protocol("falcon")
    assert (robosense.requires_stop, robosense.success_distance, robosense.success_distance_kind,
            robosense.psc_threshold) == (False, 1.0, "euclidean", 1.05)
    assert (falcon.requires_stop, falcon.success_distance, falcon.success_distance_kind,
            falcon.psc_threshold) == (True, 0.2, "geodesic", 1.0)
    assert all(protocol.name == name for name, protocol in PROTOCOLS.items())


def test_unknown_protocol_lists_valid_names():
    with pytest.raises(ValueError, match=r"'habitat'.*\['falcon', 'robosense'\]"):
        get_protocol("habitat")


def test_bad_protocol_fields():
    with pytest.raises(ValueError, match="success_distance_kind"):
        Protocol(name="x", requires_stop=True, success_distance=1.0, success_distance_kind="manhattan",
                 psc_threshold=1.0)
    with pytest.raises(ValueError, match="psc_threshold"):
        Protocol(name="x", requires_stop=True, success_distance=1.0, success_distance_kind="geodesic",
                 psc_threshold=0.0)
