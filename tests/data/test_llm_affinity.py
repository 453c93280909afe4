"""scripts/llm_affinity.py against a fake OpenAI-compatible server on 127.0.0.1."""

import importlib.util
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from gmn.data.priors import load_prior
from gmn.data.vocabulary import load_vocabulary

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("llm_affinity", ROOT / "scripts" / "llm_affinity.py")
llm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(llm)

CATS = ["Pan", "Pot", "StoveBurner", "Television"]
SCORES = {("pan", "pot"): 0.8, ("pan", "stove burner"): 0.9, ("pan", "television"): 0.05,
          ("pot", "stove burner"): 0.95, ("pot", "television"): 0.04, ("stove burner", "television"): 0.02}


class FakeLLM:
    """Answers the pair named in the message; ``script`` maps a pair to a list of replies to give first."""

    def __init__(self):
        self.requests = []
        self.script = {}
        self.fail_next = 0
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                fake.requests.append({"path": self.path, "auth": self.headers.get("Authorization"), "body": body})
                if fake.fail_next:
                    fake.fail_next -= 1
                    self.send_response(503)
                    self.end_headers()
                    self.wfile.write(b"overloaded")
                    return
                msg = body["messages"][0]["content"]
                a = msg.split("Object A: ")[1].split("\n")[0]
                b = msg.split("Object B: ")[1].split("\n")[0]
                key = tuple(sorted((a, b)))
                queued = fake.script.get(key)
                reply = queued.pop(0) if queued else f"They share a room, roughly.\nScore: {SCORES[key]}"
                out = json.dumps({"id": "x", "object": "chat.completion", "model": body["model"],
                                  "choices": [{"index": 0, "finish_reason": "stop",
                                               "message": {"role": "assistant", "content": reply}}]}).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(out)))
                self.end_headers()
                self.wfile.write(out)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()


@pytest.fixture
def fake():
    f = FakeLLM()
    yield f
    f.server.shutdown()
    f.server.server_close()


@pytest.fixture
def vocab_file(tmp_path):
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps({"name": "tiny", "categories": CATS, "room_types": {"kitchen": CATS}}))
    return path


def run(fake, vocab_file, tmp_path, *extra):
    return llm.main(["--vocabulary", str(vocab_file), "--base-url", fake.url, "--model", "fake-1",
                     "--api-key-env", "GMN_TEST_KEY", "--cache", str(tmp_path / "cache.jsonl"),
                     "--out", str(tmp_path / "A.json"), *extra])


def expected_matrix():
    A = np.eye(4)
    for i in range(4):
        for j in range(i + 1, 4):
            key = tuple(sorted((llm.category_phrase(CATS[i]), llm.category_phrase(CATS[j]))))
            A[i, j] = A[j, i] = SCORES[key]
    return A


def test_full_run_writes_matrix_cache_and_provenance(fake, vocab_file, tmp_path, monkeypatch):
    monkeypatch.setenv("GMN_TEST_KEY", "sk-test")
    run(fake, vocab_file, tmp_path, "--heatmap", str(tmp_path / "A.png"))
    assert (tmp_path / "A.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(fake.requests) == 6  # one per unordered pair
    assert all(r["path"] == "/v1/chat/completions" and r["auth"] == "Bearer sk-test" for r in fake.requests)
    assert fake.requests[0]["body"]["model"] == "fake-1"
    assert llm.PAPER_PROMPT in fake.requests[0]["body"]["messages"][0]["content"]
    doc = json.loads((tmp_path / "A.json").read_text())
    assert doc["prompt"] == llm.PAPER_PROMPT and doc["model"] == "fake-1" and doc["categories"] == CATS
    vocab = load_vocabulary(str(vocab_file))
    np.testing.assert_allclose(load_prior(str(tmp_path / "A.json"), vocab), expected_matrix(), atol=1e-6)
    lines = (tmp_path / "cache.jsonl").read_text().splitlines()
    assert len(lines) == 6 and {"a", "b", "model", "score", "reply", "date"} <= set(json.loads(lines[0]))


def test_resume_skips_cached_pairs(fake, vocab_file, tmp_path):
    cache = tmp_path / "cache.jsonl"
    cached = [{"a": "Pot", "b": "Pan", "model": "fake-1", "score": 0.5, "reply": "0.5", "date": "2026-01-01"},
              {"a": "Pan", "b": "Television", "model": "other-model", "score": 0.9, "reply": "0.9",
               "date": "2026-01-01"}]
    cache.write_text("".join(json.dumps(r) + "\n" for r in cached))
    run(fake, vocab_file, tmp_path)
    asked = {tuple(sorted(r["body"]["messages"][0]["content"].split("Object ")[k].split("\n")[0][3:]
                          for k in (1, 2))) for r in fake.requests}
    assert len(fake.requests) == 5 and ("pan", "pot") not in asked  # the other model's answer is not reused
    A = load_prior(str(tmp_path / "A.json"), load_vocabulary(str(vocab_file)))
    assert A[0, 1] == pytest.approx(0.5)  # the cached answer, not the server's 0.8
    assert A[0, 3] == pytest.approx(0.05)
    # A second run asks nothing.
    fake.requests.clear()
    run(fake, vocab_file, tmp_path)
    assert fake.requests == []


def test_malformed_answer_is_asked_again(fake, vocab_file, tmp_path):
    fake.script[("pan", "pot")] = ["Somewhere between 0.6 and 0.8", "I cannot say."]
    run(fake, vocab_file, tmp_path, "--retries", "2")
    assert len(fake.requests) == 8  # 6 pairs + 2 re-asks
    assert load_prior(str(tmp_path / "A.json"), load_vocabulary(str(vocab_file)))[0, 1] == pytest.approx(0.8)


def test_never_parsing_answer_fails_clearly_and_keeps_progress(fake, vocab_file, tmp_path):
    fake.script[("pot", "television")] = ["1.7"] * 10
    with pytest.raises(SystemExit, match=r"pair Pot / Television: no reply parsed.*after 2 tries"):
        run(fake, vocab_file, tmp_path, "--retries", "1")
    assert not (tmp_path / "A.json").exists()
    assert len((tmp_path / "cache.jsonl").read_text().splitlines()) == 4  # pairs answered before it are kept


def test_server_error_is_retried(fake, vocab_file, tmp_path):
    fake.fail_next = 1
    run(fake, vocab_file, tmp_path)
    assert len(fake.requests) == 7


def test_offline_needs_every_pair_cached(vocab_file, tmp_path):
    with pytest.raises(SystemExit, match="--offline: 6 pairs have no cached answer"):
        llm.main(["--vocabulary", str(vocab_file), "--offline", "--model", "m", "--cache",
                  str(tmp_path / "none.jsonl"), "--out", str(tmp_path / "A.json")])


@pytest.mark.parametrize("reply, score", [("0.7", 0.7), ("Reasoning about 3 meters.\n**Score: 0.35**", 0.35),
                                          ("1", 1.0), (".5", 0.5), ("x\n0.0.", 0.0)])
def test_parse_score_accepts(reply, score):
    assert llm.parse_score(reply) == score


@pytest.mark.parametrize("reply", ["", "0.6 - 0.8", "high", "1.2", "-0.1", "0.7\nso, high"])
def test_parse_score_rejects(reply):
    with pytest.raises(ValueError):
        llm.parse_score(reply)


def test_shipped_cache_rebuilds_the_shipped_matrices(tmp_path):
    shipped = ROOT / "gmn" / "data" / "priors"
    for name in ("ai2thor", "robothor"):
        doc = json.loads((shipped / f"llm_{name}.json").read_text())
        llm.main(["--vocabulary", name, "--offline", "--model", doc["model"],
                  "--cache", str(shipped / "llm_pairs_claude.jsonl"), "--out", str(tmp_path / f"{name}.json")])
        vocab = load_vocabulary(name)
        np.testing.assert_array_equal(load_prior(str(tmp_path / f"{name}.json"), vocab), load_prior("llm", vocab))
