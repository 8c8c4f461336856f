"""The agent contract's records: made by ``filled_at_once``'s ``__init__``, the same as a frozen dataclass's."""

import dataclasses

import pytest

from agents.api import Action, Observation, RxFrame, TxFrame, filled_at_once


def frozen_twin(cls: type) -> type:
    """``cls``'s fields in a plain frozen dataclass: what its instances must equal."""
    return dataclasses.make_dataclass(cls.__name__, [(f.name, f.type, f) for f in dataclasses.fields(cls)],
                                      frozen=True)


@pytest.mark.parametrize("cls, args, kwargs", [
    (Observation, (1.5, 3, (0.1,) * 8, (0.9,) * 3, (10, -4)), {}),
    (Observation, (), dict(t_s=1.5, tick=3, proximity=(), floor=(), wheel_steps=(0, 0), rx=(RxFrame(b"x", 2, -70.0,
                                                                                                 1.0),),
                           camera_pan_rad=0.25, fiducials=None)),
    (Action, (), {}),
    (Action, ((1.0, -1.0),), dict(tx=(TxFrame(b"ab"),), leds=(1, 0))),
    (RxFrame, (b"\x01", 7, -81.5, 2.0), {}),
    (TxFrame, (b"\x01",), {}),
    (TxFrame, (b"\x01", 3), {}),
])
def test_a_record_equals_the_frozen_dataclass_it_stands_for(cls, args, kwargs):
    made, twin = cls(*args, **kwargs), frozen_twin(cls)(*args, **kwargs)
    assert made.__dict__ == twin.__dict__ and list(made.__dict__) == list(twin.__dict__)
    assert made == cls(*args, **kwargs) and hash(made) == hash(cls(*args, **kwargs))
    assert dataclasses.replace(made) == made
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.__setattr__(dataclasses.fields(cls)[0].name, None)


def test_a_record_refuses_what_its_dataclass_refuses():
    with pytest.raises(TypeError):
        Observation(1.0, 2)  # fields without defaults missing
    with pytest.raises(TypeError):
        Action(wheel=(0.0, 0.0))  # no such field
    with pytest.raises(TypeError):
        TxFrame(b"", 1, 2)  # one too many


def test_fields_it_cannot_fill_at_once_are_refused():
    @dataclasses.dataclass(frozen=True)
    class WithFactory:
        items: list = dataclasses.field(default_factory=list)
    with pytest.raises(TypeError, match="items"):
        filled_at_once(WithFactory)
