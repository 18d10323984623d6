"""How both command lines (``gcs`` and ``sitl``) explain themselves: one help formatter, and the
fault kinds written from the fault parser's own lists.

The formatter ends every option's help with its default (argparse.ArgumentDefaultsHelpFormatter's
rule), except where the help says it already (``default: ...``, written out where the bare
value would read "None") and for flags and required options, which have none to show. The
description and the epilog keep their line breaks (exit statuses, keys), and a line longer than
the terminal is wrapped at words with a hanging indent, so ``--help`` reads whole at 80 columns.
"""
from __future__ import annotations

import argparse
import textwrap

from contract.faults import ANCHORS, KINDS


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    def _get_help_string(self, action):
        text = action.help or ""
        if ("default:" in text or "(default " in text or action.required or action.nargs == 0
                or not action.option_strings or action.default is None or action.default is argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"

    def _split_lines(self, text, width):
        # an option's help: wrapped at spaces only, never inside mavlink-udp://...
        return textwrap.wrap(" ".join(text.split()), width, break_long_words=False, break_on_hyphens=False)

    def _fill_text(self, text, width, indent):
        """Reflow each entry to ``width``: an entry is a line and the more-indented lines under
        it (its continuation); a line ending in ':' is a heading of its own; blank lines stay."""
        entries: list[list[str]] = []
        for line in text.splitlines():
            lead = len(line) - len(line.lstrip())
            if (not line.strip() or not entries or not entries[-1][0].strip() or entries[-1][0].endswith(":")
                    or lead <= len(entries[-1][0]) - len(entries[-1][0].lstrip())):
                entries.append([line])
            else:
                entries[-1].append(line)
        out = []
        for entry in entries:
            first = entry[0]
            lead = len(first) - len(first.lstrip())
            if len(entry) > 1:
                hang = len(entry[1]) - len(entry[1].lstrip())
            else:       # a list entry ("  0  the vehicle ...") continues under its text
                head = first.strip().split("  ", 1)
                hang = lead + (len(head[0]) + 2 if len(head) == 2 and len(head[0]) <= 4 else 0)
            body = " ".join(line.strip() for line in entry)
            out.extend(textwrap.wrap(body, width, initial_indent=indent + " " * lead,
                                     subsequent_indent=indent + " " * hang, break_long_words=False,
                                     break_on_hyphens=False) or [""])
        return "\n".join(out)


def fault_kinds_text() -> str:
    """``--inject``'s syntax with every kind and anchor the parser accepts (contract/faults.py), so
    a new kind shows up in both command lines by itself. One line: the formatter wraps it."""
    return (f"--inject KIND@START[:DURATION]: KIND is one of {', '.join(KINDS)}; START is a simulated time in s, "
            f"or {'/'.join(a + '+T' for a in ANCHORS)} (T s after the first lift-off); DURATION in s, each kind "
            f"has a default (docs/reliability.md)")
