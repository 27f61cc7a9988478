"""The model card: what a model learned from (its crops' generator), carried from training to the
exported metadata, and gat_eval's reports written into it, refused for the wrong set or file."""
import json

import pytest

from gat_training.card import CardError, add_evaluation, card_from_checkpoint, train_record
from gat_training.export import export_model_dir
from gat_training.model.gat import GAT, ModelConfig
from gat_training.train import load_checkpoint, save_checkpoint


def _index(package, n=3):
    return {"generator": {"package": package, "domain": "train_dr2"}, "samples": [{"id": i} for i in range(n)]}


def test_the_labels_source_follows_the_crops_generator():
    sim = train_record(_index("gat_training.datagen"))
    video = train_record(_index("egovideo_labels", n=5))
    assert sim["learned_from"].startswith("ground-truth part masks") and sim["crops"] == 3
    assert video["learned_from"].startswith("video pseudo-labels") and video["crops"] == 5
    assert train_record(_index("elsewhere"))["learned_from"].startswith("unknown")
    assert train_record({})["learned_from"].startswith("unknown") and train_record({})["crops"] == 0


def _report(path, domain, model_file="model.onnx", miou=0.61, depth=True):
    path.write_text(json.dumps({"miou": miou, "f1": 0.7, "acc": 0.8, "count": 4, "depth_injector": depth,
                                "model_file": model_file, "dataset_generator": {"domain": domain}}))
    return path


def test_export_writes_the_card_and_gat_eval_reports_fill_it(tmp_path):
    ck = tmp_path / "model.pt"
    record = train_record(_index("egovideo_labels"))
    save_checkpoint(ck, GAT(ModelConfig(pretrained=False)), {"train": {"seed": 3}}, {"iter": 0, "train_data": record})
    assert load_checkpoint(ck)[1]["train_data"] == record
    out = export_model_dir(ck, tmp_path / "model")
    card = json.loads((out / "metadata.json").read_text())["card"]
    assert card["learned_from"].startswith("video pseudo-labels")
    assert card["train_data"]["crops"] == 3 and card["seeds"] == [3] and card["evaluations"] == {}

    add_evaluation(out, "aed_sim", _report(tmp_path / "a.json", "aed_sim"))
    add_evaluation(out, "aed_sim", _report(tmp_path / "b.json", "aed_sim", "model_int8.onnx", 0.6))
    add_evaluation(out, "aed_sim", _report(tmp_path / "c.json", "aed_sim", "model_no_depth.onnx", 0.5, False))
    card = add_evaluation(out, "aed_sim_2", _report(tmp_path / "d.json", "aed_sim_2", miou=0.55))
    assert {g: e["miou"] for g, e in card["evaluations"]["aed_sim"].items()} == {
        "fp32": 0.61, "int8": 0.6, "fp32_no_depth": 0.5}
    assert card["evaluations"]["aed_sim_2"]["fp32"]["miou"] == 0.55
    assert json.loads((out / "metadata.json").read_text())["card"] == card

    # a report on another set, an unknown set, or a file that is no report changes nothing
    before = (out / "metadata.json").read_text()
    for test_set, report in [("aed_sim_2", _report(tmp_path / "e.json", "aed_sim")),
                             ("val", _report(tmp_path / "f.json", "val"))]:
        with pytest.raises(CardError):
            add_evaluation(out, test_set, report)
    (tmp_path / "g.json").write_text("[]")
    with pytest.raises(CardError):
        add_evaluation(out, "aed_sim", tmp_path / "g.json")
    assert (out / "metadata.json").read_text() == before


def test_a_checkpoint_without_a_training_record_says_so():
    card = card_from_checkpoint({"config": {}})
    assert card["learned_from"].startswith("unknown") and card["seeds"] == []
