"""What the tests share: the small decks (decks.py) and the physics scenes (scenes.py).
tests/ is on sys.path (pytest puts the rootdir conftest's folder there): `from helpers.decks import TINY_BED`."""
