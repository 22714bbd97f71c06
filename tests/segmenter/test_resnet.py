"""ResNet18 laid out as torchvision's, and loading state dict files."""
from __future__ import annotations

import pytest
import torch

from segmenter.errors import ModelFileError
from segmenter.resnet import ResNet18, load_state_dict_file, resnet18

# A sample of torchvision.models.resnet18().state_dict() keys (torchvision 0.x, all versions).
TORCHVISION_KEYS = [
    "conv1.weight", "bn1.weight", "bn1.bias", "bn1.running_mean", "bn1.running_var",
    "bn1.num_batches_tracked", "layer1.0.conv1.weight", "layer1.0.bn1.weight",
    "layer1.0.conv2.weight", "layer1.1.bn2.running_var", "layer2.0.downsample.0.weight",
    "layer2.0.downsample.1.running_mean", "layer3.1.conv2.weight", "layer4.0.downsample.1.bias",
    "layer4.1.bn2.running_var", "fc.weight", "fc.bias",
]


def test_state_dict_keys_match_torchvision():
    sd = ResNet18().state_dict()
    for key in TORCHVISION_KEYS:
        assert key in sd, key
    assert len(sd) == 122  # torchvision resnet18: 62 parameters + 60 batch-norm buffers
    assert sum(p.numel() for p in ResNet18().parameters()) == 11_689_512
    assert tuple(sd["fc.weight"].shape) == (1000, 512)
    assert tuple(sd["layer2.0.downsample.0.weight"].shape) == (128, 64, 1, 1)
    assert not any(k.startswith("layer1.0.downsample") for k in sd)


def test_pooled_features_are_512d():
    net = ResNet18(num_classes=9).eval()
    with torch.inference_mode():
        assert tuple(net.features(torch.zeros(2, 3, 32, 32)).shape) == (2, 512)
        assert tuple(net(torch.zeros(1, 3, 32, 32)).shape) == (1, 9)


def test_weights_file_round_trip_and_new_head(tmp_path):
    src = ResNet18()
    path = tmp_path / "resnet18.pth"
    torch.save(src.state_dict(), path)
    net = resnet18(str(path), num_classes=9)
    assert net.fc.out_features == 9
    assert torch.equal(net.layer4[1].bn2.running_var, src.layer4[1].bn2.running_var)
    assert torch.equal(net.conv1.weight, src.conv1.weight)
    torch.save({"state_dict": src.state_dict()}, tmp_path / "ckpt.pth")
    load_state_dict_file(ResNet18(), tmp_path / "ckpt.pth")


def test_bad_weight_files_give_one_line_errors(tmp_path):
    with pytest.raises(ModelFileError, match="no such file"):
        resnet18(str(tmp_path / "missing.pth"))
    (tmp_path / "text.pth").write_text("not a checkpoint")
    with pytest.raises(ModelFileError, match="is not a torch state dict"):
        resnet18(str(tmp_path / "text.pth"))
    torch.save([1, 2, 3], tmp_path / "list.pth")
    with pytest.raises(ModelFileError, match="is not a state dict"):
        resnet18(str(tmp_path / "list.pth"))
    sd = ResNet18().state_dict()
    sd["layer9.weight"] = sd.pop("layer4.1.bn2.running_var")
    torch.save(sd, tmp_path / "renamed.pth")
    with pytest.raises(ModelFileError) as e:
        resnet18(str(tmp_path / "renamed.pth"))
    assert "layer4.1.bn2.running_var" in str(e.value) and "\n" not in str(e.value)
