"""Batch planning without workers: the query schema and its errors, seeds, generators, the store, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from manip_planner.batch import (
    DatasetMismatchError,
    DuplicateQueryIdError,
    QueryFileError,
    RayUnavailableError,
    check_queries,
    mbm_queries,
    plan_many,
    query_seed,
    random_queries,
    read_queries,
    write_queries,
)
from manip_planner.batch.store import SCHEMA, ResultStore, load_results, part_files
from manip_planner.cli import main
from manip_planner.errors import InvalidParameterError, UnknownNameError

MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"
GOOD = {"id": "a", "robot": "panda", "scene": "shelf", "start": "home", "goal": [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]}


def _jsonl(path: Path, rows: list[object]) -> Path:
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in rows))
    return path


# --------------------------------------------------------------------------- schema
def test_a_good_query_is_read_with_defaults(tmp_path):
    (q,) = read_queries(_jsonl(tmp_path / "q.jsonl", [GOOD]))
    assert (q.id, q.robot, q.scene, q.start, q.planner, q.time_limit) == ("a", "panda", {"name": "shelf"}, "home",
                                                                           "apf-rrt-connect", 1.0)
    assert q.goal == (0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8)


def test_scene_forms_file_and_inline(tmp_path):
    scene_file = Path(__file__).resolve().parents[1] / "scenes" / "cage.toml"
    inline = {"name": "one-box", "obstacles": [{"type": "box", "pos": [0.5, 0, 0.3], "half_extents": [0.05, 0.05, 0.05]}]}
    qs = read_queries(_jsonl(tmp_path / "q.jsonl", [
        {**GOOD, "id": 1, "scene": str(scene_file)},
        {**GOOD, "id": 2, "scene": inline, "planner": "rrt-connect(step=0.3)", "time_limit": 0.25},
    ]))
    assert qs[0].id == "1" and qs[0].scene == {"file": str(scene_file)} and qs[0].scene_label == "cage"
    assert qs[1].scene["obstacles"] == inline["obstacles"] and qs[1].planner == "rrt-connect(step=0.3)"
    assert qs[1].world_key.startswith("panda|inline:")


@pytest.mark.parametrize(
    "change,field,words",
    [
        ({"robot": "r2d2"}, "robot", ["unknown robot", "panda"]),
        ({"scene": "moon"}, "scene", ["unknown scene", "shelf"]),
        ({"start": "nowhere"}, "start", ["unknown configuration", "home"]),
        ({"goal": [0.0, 1.0]}, "goal", ["2 joint values", "7"]),
        ({"goal": [0.0] * 6 + [float("nan")]}, "goal", ["finite"]),
        ({"goal": "x", "start": 3}, "start", ["configuration name or a list"]),
        ({"planner": "a-star"}, "planner", ["unknown planner", "rrt-connect"]),
        ({"planner": "apf-rrt-connect(step=-1)"}, "planner", ["step", "> 0"]),
        ({"planner": "ompl-rrtconnect"}, "planner", ["our planners"]),
        ({"planner": "rrt-connect,apf-rrt-connect"}, "planner", ["one planner"]),
        ({"time_limit": 0}, "time_limit", ["> 0"]),
        ({"time_limit": "1"}, "time_limit", ["number"]),
        ({"id": ""}, "id", ["non-empty"]),
        ({"colour": "red"}, "colour", ["not a query key"]),
        ({"scene": {"obstacles": [{"type": "box", "pos": [0, 0, 0]}]}}, "scene.obstacles[0].half_extents", ["missing"]),
        ({"scene": {"obstacles": [{"type": "cone", "pos": [0, 0, 0]}]}}, "scene.obstacles[0].type", ["box"]),
        ({"scene": {"obstacles": "none"}}, "scene.obstacles", ["list"]),
    ],
)
def test_a_malformed_line_names_its_line_and_field(tmp_path, change, field, words):
    bad = {**GOOD, "id": "b", **change}
    path = _jsonl(tmp_path / "q.jsonl", [GOOD, "", bad])
    with pytest.raises(QueryFileError) as info:
        read_queries(path)
    msg = str(info.value)
    assert info.value.line == 3 and info.value.field == field, msg
    assert msg.startswith(f"{path}:3: field {field!r}"), msg
    for w in words:
        assert w in msg, msg


def test_missing_field_and_bad_json_name_the_line(tmp_path):
    missing = {k: v for k, v in GOOD.items() if k != "goal"}
    with pytest.raises(QueryFileError, match=r"q\.jsonl:2: field 'goal': is missing"):
        read_queries(_jsonl(tmp_path / "q.jsonl", [GOOD, missing]))
    with pytest.raises(QueryFileError, match=r"r\.jsonl:2: field '\(syntax\)': is not valid JSON"):
        read_queries(_jsonl(tmp_path / "r.jsonl", [GOOD, '{"id": "b",']))
    with pytest.raises(QueryFileError, match="does not exist"):
        read_queries(tmp_path / "none.jsonl")


def test_duplicate_ids_are_refused_naming_both_lines(tmp_path):
    with pytest.raises(DuplicateQueryIdError, match=r"'a' on line 3 repeats line 1"):
        read_queries(_jsonl(tmp_path / "q.jsonl", [GOOD, {**GOOD, "id": "b"}, GOOD]))
    with pytest.raises(DuplicateQueryIdError):  # 7 and "7" are one id
        check_queries([{**GOOD, "id": 7}, {**GOOD, "id": "7"}])


def test_parquet_query_files_read_like_jsonl(tmp_path):
    rows = [{**GOOD, "goal": json.dumps(GOOD["goal"])}, {**GOOD, "id": "b", "start": "ready", "goal": "home"}]
    pq.write_table(pa.Table.from_pylist(rows), tmp_path / "q.parquet")
    qs = read_queries(tmp_path / "q.parquet")
    assert [q.id for q in qs] == ["a", "b"] and qs[0].goal == tuple(GOOD["goal"]) and qs[1].start == "ready"
    pq.write_table(pa.Table.from_pylist([GOOD, {**GOOD, "id": "b", "robot": "r2d2"}]), tmp_path / "bad.parquet")
    with pytest.raises(QueryFileError, match=r"bad\.parquet:2: field 'robot'"):
        read_queries(tmp_path / "bad.parquet")


def test_written_queries_read_back_equal(tmp_path):
    qs = random_queries("shelf", 5, seed=3)
    assert read_queries(write_queries(tmp_path / "q.jsonl", qs)) == qs
    assert not list(tmp_path.glob(".*.tmp"))


# --------------------------------------------------------------------------- seeds and generators
def test_query_seed_is_a_sha256_of_batch_seed_and_id():
    import hashlib

    expected = int.from_bytes(hashlib.sha256(b"5|box/11").digest()[:8], "little") & (2**63 - 1)
    assert query_seed(5, "box/11") == expected
    assert query_seed(5, "box/11") != query_seed(6, "box/11") != query_seed(5, "box/12")
    with pytest.raises(InvalidParameterError):
        query_seed(-1, "a")


def test_random_queries_are_free_and_depend_only_on_the_seed():
    from manip_planner.spaces.arm import ArmSpace

    a, b = random_queries("shelf", 6, seed=4), random_queries("shelf", 6, seed=4)
    assert a == b and a != random_queries("shelf", 6, seed=5)
    space = ArmSpace("panda", "shelf")
    for q in a:
        assert space.is_valid(space.validate_state(q.start)) and space.is_valid(space.validate_state(q.goal))
    with pytest.raises(UnknownNameError):
        random_queries("moon", 1)


def test_mbm_queries_cycle_the_problems_with_unique_ids():
    qs = mbm_queries([MBM / "box.json"], split="dev", count=25)
    assert len(qs) == 25 and len({q.id for q in qs}) == 25
    assert qs[0].id == "box/1" and qs[10].id == "box/1#1" and qs[10].scene == qs[0].scene
    assert qs[0].scene["obstacles"] and qs[0].scene is qs[10].scene  # one scene object shared (memory)


# --------------------------------------------------------------------------- store
def test_store_refuses_another_query_source_and_another_seed(tmp_path):
    ResultStore(tmp_path / "out", "h1" * 32, 0).close()
    with pytest.raises(DatasetMismatchError, match="another query source"):
        ResultStore(tmp_path / "out", "h2" * 32, 0)
    with pytest.raises(DatasetMismatchError, match="batch seed 0, not 1"):
        ResultStore(tmp_path / "out", "h1" * 32, 1)
    (tmp_path / "file").write_text("x")
    with pytest.raises(InvalidParameterError, match="not a folder"):
        ResultStore(tmp_path / "file", "h1" * 32, 0)


def test_parts_are_whole_files_and_stale_temporaries_are_removed(tmp_path):
    ResultStore(tmp_path, "h" * 64, 0, rows_per_part=2).close()
    (tmp_path / ".part-x.parquet.abc.tmp").write_bytes(b"half a part")
    store = ResultStore(tmp_path, "h" * 64, 0, rows_per_part=2)
    assert not list(tmp_path.glob("*.tmp"))
    for i in range(5):
        store.add({"id": f"q{i}", "status": "solved", "path": [[0.0, 1.0], [1.0, 2.0]]})
    assert len(part_files(tmp_path)) == 2  # 4 rows written, 1 buffered
    store.flush()
    table = load_results(tmp_path)
    assert table.schema == SCHEMA and table.column("id").to_pylist() == [f"q{i}" for i in range(5)]
    assert table.column("path").to_pylist()[0] == [[0.0, 1.0], [1.0, 2.0]]
    assert store.done_ids() == {f"q{i}" for i in range(5)}


def test_plan_many_refuses_a_dataset_of_another_query_file_before_any_work(tmp_path):
    a = _jsonl(tmp_path / "a.jsonl", [GOOD])
    b = _jsonl(tmp_path / "b.jsonl", [{**GOOD, "id": "other"}])
    out = tmp_path / "out"
    ResultStore(out, __import__("manip_planner.batch.queries", fromlist=["x"]).file_hash(a), 0).close()
    with pytest.raises(DatasetMismatchError, match="another query source"):
        plan_many(b, out=out, progress=False)
    assert not part_files(out)


def test_unreachable_ray_address_is_a_typed_error_before_any_work(tmp_path):
    q = _jsonl(tmp_path / "q.jsonl", [GOOD])
    with pytest.raises(RayUnavailableError, match="cannot reach a Ray cluster at '127.0.0.1:9'"):
        plan_many(q, out=tmp_path / "out", engine="ray", address="127.0.0.1:9", progress=False)
    with pytest.raises(RayUnavailableError, match="HOST:PORT"):
        plan_many(q, out=tmp_path / "out", engine="ray", address="nonsense", progress=False)
    assert not (tmp_path / "out").exists()


def test_bad_engine_settings_are_typed_errors(tmp_path):
    q = _jsonl(tmp_path / "q.jsonl", [GOOD])
    with pytest.raises(UnknownNameError, match="ray"):
        plan_many(q, out=tmp_path / "o", engine="spark", progress=False)
    with pytest.raises(InvalidParameterError, match="workers"):
        plan_many(q, out=tmp_path / "o", workers=0, progress=False)
    with pytest.raises(InvalidParameterError, match="address"):
        plan_many(q, out=tmp_path / "o", address="127.0.0.1:6379", progress=False)
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- command line
def test_cli_bad_input_exits_2_with_the_line_and_field(tmp_path, capsys):
    q = _jsonl(tmp_path / "q.jsonl", [GOOD, {**GOOD, "id": "b", "goal": "elsewhere"}])
    assert main(["batch", str(q), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "q.jsonl:2: field 'goal'" in err and "elsewhere" in err
    assert main(["batch", "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "--generate" in capsys.readouterr().err
    assert main(["batch", "--generate", "random", "--out", str(tmp_path / "out")]) == 2
    assert "--scene and --count" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
