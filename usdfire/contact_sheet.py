"""The contact sheet: images tiled on a grid, each with optional caption lines (Pillow).

Each tile is the image scaled to ``thumb_width`` pixels wide, with a white-on-
dark caption strip below holding one line per caption line (for a wedge: its
name, then ``attr = value`` for every varied attribute; for frames of a shot:
none). A missing image (a failed frame or wedge) becomes a grey tile saying so,
so the sheet always has one tile per entry.
"""
from __future__ import annotations

import os
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

BACKGROUND = (18, 18, 18)
CAPTION = (235, 235, 235)


def _font(size: int):
    return ImageFont.load_default(size=size)


def contact_sheet(tiles: list, out_png: str | os.PathLike, columns: int = 4,
                  thumb_width: int = 320, font_size: int = 13) -> Path:
    """Write the sheet to ``out_png`` (atomically) and return its path.

    ``tiles``: in order, each an image path, or ``(image path or None, caption lines)``.
    """
    if not tiles:
        raise ValueError("contact_sheet: no images")
    tiles = [(t, []) if isinstance(t, (str, os.PathLike)) else (t[0], list(t[1])) for t in tiles]
    font = _font(font_size)
    line_h = font_size + 5
    thumbs = []
    for path, _lines in tiles:
        if path and Path(path).is_file():
            im = Image.open(path).convert("RGB")
            h = max(1, round(im.height * thumb_width / im.width))
            thumbs.append(im.resize((thumb_width, h), Image.LANCZOS))
        else:
            thumbs.append(None)
    img_h = max((t.height for t in thumbs if t is not None), default=round(thumb_width * 9 / 16))
    most = max(len(lines) for _p, lines in tiles)
    cap_h = 6 + line_h * most if most else 0
    cols = min(columns, len(tiles))
    rows = -(-len(tiles) // cols)
    pad = 4
    tile_w, tile_h = thumb_width + pad, img_h + cap_h + pad
    sheet = Image.new("RGB", (cols * tile_w + pad, rows * tile_h + pad), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    for i, ((_p, lines), thumb) in enumerate(zip(tiles, thumbs)):
        r, c = divmod(i, cols)
        x, y = pad + c * tile_w, pad + r * tile_h
        if thumb is None:
            draw.rectangle([x, y, x + thumb_width - 1, y + img_h - 1], fill=(90, 90, 90))
            draw.text((x + 8, y + img_h // 2 - line_h // 2), "no image (failed)", fill=CAPTION, font=font)
        else:
            sheet.paste(thumb, (x, y))
        for k, line in enumerate(lines):
            draw.text((x + 4, y + img_h + 4 + k * line_h), line, fill=CAPTION, font=font)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{os.getpid()}{out.suffix}")
    sheet.save(tmp, format="PNG")
    os.replace(tmp, out)
    return out
