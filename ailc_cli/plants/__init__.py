"""Robot arms, one module per kind; the contract is in :mod:`.base`."""

from . import two_link

#: plant ``kind:`` -> module implementing the contract of :mod:`.base`
PLANTS = {"two_link_planar": two_link}

__all__ = ["PLANTS", "two_link"]
