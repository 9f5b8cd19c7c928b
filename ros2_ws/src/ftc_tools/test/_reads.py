"""Count how often the real bag reader goes through an MCAP file (no data is replaced)."""

from __future__ import annotations


def count_passes(monkeypatch) -> list:
    """The files ``bag_reader`` scans from now on, one entry per pass over a file.

    Wraps the reader's own ``_Scan.messages`` (the only place a file's records
    are read) with a counter that calls it unchanged.
    """
    from ftc_tools import bag_reader

    passes: list = []
    real = bag_reader._Scan.messages

    def counted(self):
        passes.append(self.path)
        return real(self)

    monkeypatch.setattr(bag_reader._Scan, "messages", counted)
    return passes
