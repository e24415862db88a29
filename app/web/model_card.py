"""Model cards of the policies: the Markdown file of a policy and the figures it shows."""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from fastapi import HTTPException
from markdown_it import MarkdownIt

from app.web.context import WebContext
from policies.shipping.model_card import NAME_PATTERN, ShippedFiles

MARKDOWN = MarkdownIt("commonmark", {"html": False}).enable("table")
"""Renders model cards (raw HTML in them is escaped)."""


def model_card_path(policy: str) -> Path | None:
    """The model card file of the shipped policy ``policy`` (:class:`policies.shipping.model_card.ShippedFiles`),
    or None (a baseline, an operator's weights file, any other name)."""
    if not isinstance(policy, str) or not NAME_PATTERN.fullmatch(policy):
        return None
    path = ShippedFiles(policy).card_markdown
    return path if path.is_file() else None


FIGURE_SUFFIXES = (".png", ".svg", ".jpg", ".jpeg")


def figures(card: Path) -> dict[str, Path]:
    """The figures the card shows or links to, by the relative path it uses (files under the
    card's folder only)."""
    out = {}
    stack = MARKDOWN.parse(card.read_text(encoding="utf-8"))
    while stack:
        token = stack.pop()
        stack.extend(token.children or ())
        src = token.attrGet("src") if token.type == "image" else token.attrGet("href")
        if not isinstance(src, str) or "://" in src or src.startswith("/") or not src.lower().endswith(FIGURE_SUFFIXES):
            continue
        relative = PurePosixPath(src)
        if ".." in relative.parts:
            continue
        path = card.parent / relative
        if path.is_file():
            out[str(relative)] = path
    return out


def loaded_model_card(ctx: WebContext) -> tuple[str, Path]:
    """(policy, card path) of the loaded policy; 404 for a policy without one (the baselines)."""
    policy = ctx.session.snapshot()["policy"]
    path = model_card_path(policy)
    if path is None:
        raise HTTPException(404, f"policy {policy!r} has no model card (the zero and random baselines have none)")
    return policy, path
