"""Draw `hairstudio new`'s guesses onto the photos: the hair mask in pink, the reference head
in yellow (its eyes, nose and mouth as crosses), the face landmarks in green.

    .venv/bin/python tools/draw-guesses.py PHOTO [PHOTO ...] -o PICTURE.png [--height 420]

Each photo is guessed on its own (its view from its name or what it shows); the pictures
are laid side by side at one height.
"""

import argparse

import cv2
import numpy as np

from hairstudio.head import HeadModel
from hairstudio.io.images import write_png
from hairstudio.photos.drawing import draw_guess
from hairstudio.photos.project import analyse_photos

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("photos", nargs="+")
parser.add_argument("-o", "--output", required=True)
parser.add_argument("--height", type=int, default=420)
args = parser.parse_args()
head = HeadModel.reference()
tiles = []
for path in args.photos:
    photo, = analyse_photos([path])
    picture = draw_guess(photo.rgb, photo.guess.camera, head, photo.hair_mask,
                         photo.face.landmarks if photo.face is not None else None,
                         f"{photo.view} ({photo.guess.method})")
    width = round(picture.shape[1] * args.height / picture.shape[0])
    tiles.append(cv2.resize(picture, (width, args.height), interpolation=cv2.INTER_AREA))
    tiles.append(np.full((args.height, 6, 3), 255, np.uint8))
write_png(args.output, np.hstack(tiles[:-1]))
print(f"wrote {args.output}")
