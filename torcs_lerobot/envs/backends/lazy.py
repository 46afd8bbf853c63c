"""`LazyView`: a `DrivingView` whose costly fields are computed only if someone reads them.

A 10 Hz env step holds its command for 5 control steps and reads only the last view's sensors and
poses; the other four views need just their events. Backends hand out the sensors and poses as
functions (over a snapshot of that control step), and the view calls each at most once.
"""

from __future__ import annotations

from typing import Any

from torcs_lerobot.driving import DrivingView


class _Lazy:
    """A field that may be set to a function: the first read calls it and keeps the result."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = "_" + name

    def __get__(self, view: Any, owner: type | None = None) -> Any:
        if view is None:
            return self
        value = view.__dict__[self.slot]
        if callable(value):
            value = view.__dict__[self.slot] = value()
        return value

    def __set__(self, view: Any, value: Any) -> None:
        view.__dict__[self.slot] = value


class LazyView(DrivingView):
    """As `DrivingView`; `sensors` ((79,) float32), `poses` ((n_cars, 4)) and `dims` may be
    zero-argument functions returning them. Reading either gives the array, so the view is a plain `DrivingView`
    to everyone (the dataclass `__init__`, `replace`, `as_state` and equality included)."""

    sensors = _Lazy()
    poses = _Lazy()
    dims = _Lazy()

    def pending(self, name: str) -> bool:
        """Whether field `name` is still a function nobody has read."""
        return callable(self.__dict__["_" + name])
