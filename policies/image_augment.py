"""Image augmentation for training vision policies: lerobot's own image transforms, applied to
the camera frames of each training item (memory-served or read through lerobot alike).

- "none": the frames as recorded.
- "affine": lerobot's RandomAffine alone on every frame (rotation within ±5°, shift within ±5% of
  the image: ±4.8 px at 96×96), the random-shift augmentation that image-based control uses so
  that a policy does not key on exact pixel positions.
- "lerobot": lerobot's default set (ImageTransformsConfig: 3 of brightness, contrast, saturation,
  hue, sharpness and affine).

Each camera of an item gets one draw, shared by the frames of its observation window, as
LeRobotDataset applies its image_transforms.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import torch

ImageAugment = Literal["none", "affine", "lerobot"]
IMAGE_AUGMENTS: tuple[ImageAugment, ...] = ("none", "affine", "lerobot")


def image_transforms(augment: ImageAugment) -> Callable[[torch.Tensor], torch.Tensor] | None:
    """lerobot's ImageTransforms for `augment` (None for "none")."""
    from lerobot.datasets.transforms import ImageTransforms, ImageTransformsConfig

    if augment == "none":
        return None
    if augment == "affine":
        default = ImageTransformsConfig().tfs["affine"]
        return ImageTransforms(ImageTransformsConfig(enable=True, max_num_transforms=1, tfs={"affine": default}))
    if augment == "lerobot":
        return ImageTransforms(ImageTransformsConfig(enable=True))
    raise ValueError(f"image augmentation must be one of {', '.join(IMAGE_AUGMENTS)}, not {augment!r}")


class AugmentedItems(torch.utils.data.Dataset):
    """The items of `items` with `transform` applied to the frames of each of `keys`, in that order
    (LeRobotDataset's: its camera_keys), one draw a key; the other features as they are."""

    def __init__(self, items: torch.utils.data.Dataset, keys: list[str], transform: Callable[[torch.Tensor], torch.Tensor]):
        self.items, self.keys, self.transform = items, list(keys), transform

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        item = dict(self.items[i])
        for key in self.keys:
            item[key] = self.transform(item[key])
        return item
