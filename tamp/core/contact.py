"""A pair of parts closer than the collision margin: the :class:`Contact` value."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Contact"]


class Contact(NamedTuple):
    """Two parts closer than the collision margin.

    Attributes
    ----------
    part : str
        The moving part: a robot link (``link_4``), ``hand`` (the hand link and its fingers)
        or a held object's id.
    other : str
        What it meets: a shelf part (``shelf.ceiling``), ``staging.table``, an object id, or
        another robot part (self-collision).
    """

    part: str
    other: str

    def __str__(self) -> str:
        return f"{self.part}~{self.other}"
