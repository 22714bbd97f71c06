"""ResNet18 in plain torch, with torchvision's exact parameter names.

torchvision cannot be imported beside this torch build, and no weights can be downloaded here, so
the network is defined in the package. Its module tree (``conv1``, ``bn1``, ``layer1.0.conv1``, ...,
``layer2.0.downsample.0``, ..., ``fc``) and initialisation follow ``torchvision.models.resnet18``,
so a torchvision ImageNet state dict a user has loads with :func:`load_state_dict_file` (the seed
fine-tunes from ImageNet). :meth:`ResNet18.features` is the 512-d global-average-pooled feature
the autoencoder reads.
"""
from __future__ import annotations

import os
from typing import Optional

import torch
from torch import nn

from segmenter.errors import ModelFileError

#: ImageNet normalisation used by torchvision's ResNet weights (RGB, after scaling to [0, 1]).
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
FEATURE_DIM = 512


def _conv3x3(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, kernel_size=3, stride=stride, padding=1, bias=False)


class BasicBlock(nn.Module):
    """torchvision's ``BasicBlock``: two 3x3 convolutions and an identity (or 1x1) shortcut."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1,
                 downsample: Optional[nn.Module] = None) -> None:
        super().__init__()
        self.conv1 = _conv3x3(inplanes, planes, stride)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = _conv3x3(planes, planes)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample
        self.stride = stride

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        if self.downsample is not None:
            identity = self.downsample(x)
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """ResNet18 (He et al. 2016) laid out exactly as torchvision's ``resnet18``."""

    def __init__(self, num_classes: int = 1000) -> None:
        super().__init__()
        self.inplanes = 64
        self.conv1 = nn.Conv2d(3, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.layer1 = self._make_layer(64, 2)
        self.layer2 = self._make_layer(128, 2, stride=2)
        self.layer3 = self._make_layer(256, 2, stride=2)
        self.layer4 = self._make_layer(512, 2, stride=2)
        self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
        self.fc = nn.Linear(512, num_classes)
        for m in self.modules():  # torchvision's initialisation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.constant_(m.weight, 1)
                nn.init.constant_(m.bias, 0)

    def _make_layer(self, planes: int, blocks: int, stride: int = 1) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes:
            downsample = nn.Sequential(
                nn.Conv2d(self.inplanes, planes, kernel_size=1, stride=stride, bias=False),
                nn.BatchNorm2d(planes),
            )
        layers = [BasicBlock(self.inplanes, planes, stride, downsample)]
        self.inplanes = planes
        layers += [BasicBlock(planes, planes) for _ in range(1, blocks)]
        return nn.Sequential(*layers)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) normalised images -> (N, 512) pooled features (no ``fc``)."""
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return torch.flatten(self.avgpool(x), 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.features(x))

    def reset_head(self, num_classes: int) -> None:
        """Replace ``fc`` (e.g. ImageNet's 1000 classes) by a fresh head for fine-tuning."""
        self.fc = nn.Linear(512, num_classes)


def load_state_dict_file(model: nn.Module, path: str | os.PathLike) -> None:
    """Load a torchvision-layout state dict from ``path`` into ``model`` (strict).

    Accepts a bare state dict or a checkpoint dict holding one under ``state_dict`` or ``model``;
    raises :class:`ModelFileError` (one line) for a missing file, a file that is not a state dict,
    or keys / shapes that do not match ResNet18.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ModelFileError(f"segmenter.visual.weights={path!r}: no such file")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # not a torch file, or holds non-tensor objects
        raise ModelFileError(f"segmenter.visual.weights={path!r} is not a torch state dict "
                             f"({type(exc).__name__}: {str(exc).splitlines()[0][:120]})") from None
    if isinstance(obj, dict) and not any(isinstance(v, torch.Tensor) for v in obj.values()):
        for key in ("state_dict", "model"):
            if isinstance(obj.get(key), dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict) or not obj or not all(
            isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in obj.items()):
        raise ModelFileError(f"segmenter.visual.weights={path!r} is not a state dict "
                             f"(a mapping of parameter names to tensors)")
    # Checkpoints saved from DataParallel prefix every key with "module.".
    if all(k.startswith("module.") for k in obj):
        obj = {k[len("module."):]: v for k, v in obj.items()}
    own = model.state_dict()
    missing = sorted(set(own) - set(obj))
    unexpected = sorted(set(obj) - set(own))
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)} keys (e.g. {', '.join(missing[:3])})")
        if unexpected:
            parts.append(f"unexpected {len(unexpected)} keys (e.g. {', '.join(unexpected[:3])})")
        raise ModelFileError(f"segmenter.visual.weights={path!r} does not match torchvision's "
                             f"ResNet18 layout: {'; '.join(parts)}")
    for k, v in obj.items():
        if tuple(v.shape) != tuple(own[k].shape):
            raise ModelFileError(f"segmenter.visual.weights={path!r}: {k} has shape "
                                 f"{tuple(v.shape)}, ResNet18 expects {tuple(own[k].shape)}")
    model.load_state_dict(obj, strict=True)


def resnet18(weights: Optional[str] = None, num_classes: int = 1000) -> ResNet18:
    """A ResNet18; with ``weights``, load that torchvision state dict (ImageNet: 1000 classes),
    then give it a fresh ``num_classes`` head if that differs."""
    if weights:
        model = ResNet18(num_classes=1000)
        try:
            load_state_dict_file(model, weights)
        except ModelFileError:
            # Maybe a checkpoint with another head size (e.g. a fine-tuned one): try that size.
            obj = None
            try:
                obj = torch.load(os.fspath(weights), map_location="cpu", weights_only=True)
            except Exception:
                pass
            w = obj.get("fc.weight") if isinstance(obj, dict) else None
            if not isinstance(w, torch.Tensor) or w.shape[0] == 1000:
                raise
            model = ResNet18(num_classes=int(w.shape[0]))
            load_state_dict_file(model, weights)
        if model.fc.out_features != num_classes:
            model.reset_head(num_classes)
        return model
    return ResNet18(num_classes=num_classes)
