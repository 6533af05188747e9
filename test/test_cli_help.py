"""`wfc --help` and every subcommand's help format (a bare % in a help text breaks argparse)."""
import argparse

from wfc_ros.tools.cli import build_parser


def test_every_help_text_formats():
    parser = build_parser()
    assert "campaign" in parser.format_help()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert len(subs.choices) >= 10
    for name, sub in subs.choices.items():
        assert sub.format_help().startswith("usage:"), name
