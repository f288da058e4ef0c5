"""Session files without a window: the body shape round-trips, an older file opens on the default body,
and an impossible body is refused in one sentence."""

from __future__ import annotations

import json

import pytest

from app.studio.session import Session, from_json, to_json
from core.body.model import Phenotype
from core.errors import UserError
from core.pipeline import Request


def test_the_body_shape_round_trips_exactly():
    body = Phenotype(height=0.9, weight=0.3125, gender=0.1)
    s = Session("studio", Request.of("sit,stand", seed=3, body=body), {"yaw": 1.0})
    back = from_json(to_json(s))
    assert back.request == s.request and back.request.body == body


def test_a_version_1_file_opens_on_the_default_body():
    data = json.loads(to_json(Session("studio", Request.of("sit,stand"))))
    data["version"] = 1
    del data["request"]["body"]
    assert from_json(json.dumps(data)).request.body == Phenotype()


@pytest.mark.parametrize("body", [{"height": 1.5}, {"wingspan": 0.5}])
def test_an_impossible_body_is_refused_as_damaged(body):
    data = json.loads(to_json(Session("studio", Request.of("sit"))))
    data["request"]["body"] = body
    with pytest.raises(UserError) as e:
        from_json(json.dumps(data), "session x.json")
    assert str(e.value) == "session x.json is damaged (a field is missing or malformed); nothing was changed."
