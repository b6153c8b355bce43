"""Run in the mmaction2 environment (``scripts/mmaction-env``), not in skelfix's: loads a pyskl
annotation file with mmaction2's own ``PoseDataset`` and pipelines and prints, as JSON, what a
training run would be fed. Arguments: the file, then ``stock`` (mmaction2's NTU 3D pipeline:
``PreNormalize3D``, ``GenSkeFeat(dataset='nturgb+d')``, ``UniformSampleFrames``, ``PoseDecode``,
``FormatGCNInput``, ``PackActionInputs``) or ``scored`` (the same without the two that assert a
3D annotation has no score: ``FormatGCNInput`` then puts the score in a fourth channel)."""

import json
import sys

import mmaction.datasets  # type: ignore[import-not-found]  # noqa: F401  (registers them)
from mmengine.registry import DefaultScope  # type: ignore[import-not-found]

DefaultScope.get_instance("skelfix-test", scope_name="mmaction")
from mmaction.datasets import PoseDataset  # noqa: E402

CLIP = 48
_TAIL = [
    {"type": "UniformSampleFrames", "clip_len": CLIP},
    {"type": "PoseDecode"},
    {"type": "FormatGCNInput", "num_person": 2},
    {"type": "PackActionInputs"},
]
PIPELINES = {
    "stock": [{"type": "PreNormalize3D"},
              {"type": "GenSkeFeat", "dataset": "nturgb+d", "feats": ["j"]}, *_TAIL],
    "scored": _TAIL,
}  # fmt: skip


def main() -> None:
    path, which = sys.argv[1], sys.argv[2]
    out = {}
    for split in ("xsub_train", "xsub_val", "xview_train", "xview_val"):
        ds = PoseDataset(ann_file=path, split=split, pipeline=PIPELINES[which], test_mode=True)
        items = []
        for i in range(len(ds)):
            item = ds[i]
            x = item["inputs"].numpy()
            sample = item["data_samples"]
            items.append({"frame_dir": ds.get_data_info(i)["frame_dir"],
                          "label": int(sample.gt_label[0]), "shape": list(x.shape),
                          "last_channel": sorted({round(float(v), 4) for v in x[..., -1].ravel()}),
                          "finite": bool((x == x).all())})  # fmt: skip
        out[split] = items
    print("RESULT " + json.dumps(out))  # mmengine logs to stdout too


if __name__ == "__main__":
    main()
