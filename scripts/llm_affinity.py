"""Build the LLM-derived affinity prior A (paper §I) by asking a chat model the paper's prompt per pair.

    # against any OpenAI-compatible endpoint (OpenAI, vLLM, llama.cpp server, Ollama's /v1, ...)
    .venv/bin/python scripts/llm_affinity.py --vocabulary ai2thor \\
        --base-url https://api.openai.com/v1 --model gpt-5 --api-key-env OPENAI_API_KEY \\
        --cache runs/llm_pairs_gpt-5.jsonl --out runs/llm_ai2thor_gpt-5.json

    # rebuild a matrix from answers already in a cache, no endpoint (how the shipped files are made)
    .venv/bin/python scripts/llm_affinity.py --vocabulary robothor --offline \\
        --model "Claude (Anthropic), answering as a gmn developer agent" \\
        --cache gmn/data/priors/llm_pairs_claude.jsonl --out gmn/data/priors/llm_robothor.json

One request per unordered pair {a, b} (N(N-1)/2 of them: 231 for 22 categories), since the
prompt's "close spatial proximity" is symmetric; A[a, b] = A[b, a] = the answer, diagonal 1. Every
answer is appended to a JSONL cache as soon as it arrives (one line per pair, keyed by the
category pair and the model), so an interrupted run resumes where it stopped and a smaller
vocabulary (RoboTHOR's 12 ⊂ AI2-THOR's 22) reuses the answers of a larger one. An answer must
contain exactly one number, in [0, 1]; otherwise the pair is asked again (``--retries``) and the
run stops with the pair and the replies if it never parses. Only the standard library is used.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

from gmn.data.embeddings import category_phrase
from gmn.data.priors import save_prior
from gmn.data.vocabulary import load_vocabulary

# The paper's prompt, verbatim (Graph-MambaNav §I).
PAPER_PROMPT = (
    "Given typical indoor scenes, estimate the likelihood that object A appears within close spatial "
    "proximity (e.g., same functional area or within a few meters) of object B. The estimation should "
    "consider both statistical co-occurrence and functional relationships between objects based on your "
    "commonsense knowledge. Return a scalar score in the range [0, 1], where 0 indicates no association "
    "and 1 indicates a strong and consistent association"
)

# The message sent for one pair: the paper's prompt, the two objects named in plain words, and an
# output instruction so that the reply can be parsed (the paper does not give its output format).
MESSAGE_TEMPLATE = (
    PAPER_PROMPT + ".\n\nObject A: {a}\nObject B: {b}\n\n"
    "Think it through, then end your reply with the score alone on the last line."
)

_NUMBER_RE = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")


def parse_score(reply: str) -> float:
    """The score in a reply: its last line must hold exactly one number, in [0, 1].

    Only the last line is read because the prompt asks for reasoning first (chain of thought),
    and that reasoning may quote other numbers ("within 3 meters"). ValueError when the last line
    has no number, several numbers ("0.6-0.8"), or a number outside [0, 1].
    """
    lines = [ln.strip() for ln in reply.strip().splitlines() if ln.strip()]
    if not lines:
        raise ValueError("empty reply: expected a score in [0, 1] on the last line")
    # Markdown bold and a closing full stop ("**Score: 0.7**.") are not part of the number.
    numbers = _NUMBER_RE.findall(lines[-1].replace("**", "").rstrip(" .!"))
    if len(numbers) != 1:
        raise ValueError(f"last line {lines[-1]!r}: expected exactly one number, found {len(numbers)}")
    score = float(numbers[0])
    if not 0.0 <= score <= 1.0:
        raise ValueError(f"last line {lines[-1]!r}: expected a score in [0, 1], got {score}")
    return score


def pair_key(a: str, b: str) -> tuple[str, str]:
    """Unordered pair key: the two category names sorted."""
    return (a, b) if a <= b else (b, a)


def read_cache(path: Path, model: str) -> dict[tuple[str, str], dict]:
    """Answers in the JSONL cache from ``model``, keyed by :func:`pair_key`."""
    answers: dict[tuple[str, str], dict] = {}
    if not path.is_file():
        return answers
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            raise SystemExit(f"{path}:{lineno}: not a JSON line (a truncated write? delete that line and rerun)")
        if rec.get("model") == model:
            answers[pair_key(rec["a"], rec["b"])] = rec
    return answers


def append_cache(path: Path, rec: dict) -> None:
    """Append one answer and flush it to disk at once, so a crash loses at most the pair in flight."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        f.write(json.dumps(rec) + "\n")
        f.flush()
        os.fsync(f.fileno())


def chat(base_url: str, model: str, message: str, api_key: str | None, temperature: float, timeout: float,
         http_retries: int = 3) -> str:
    """One OpenAI-style chat completion; returns the reply text. Retries on 429 / 5xx / network errors."""
    body = json.dumps({"model": model, "messages": [{"role": "user", "content": message}],
                       "temperature": temperature}).encode()
    headers = {"Content-Type": "application/json"}
    if api_key:
        headers["Authorization"] = f"Bearer {api_key}"
    url = base_url.rstrip("/") + "/chat/completions"
    for attempt in range(http_retries + 1):
        try:
            req = urllib.request.Request(url, data=body, headers=headers, method="POST")
            with urllib.request.urlopen(req, timeout=timeout) as resp:
                data = json.loads(resp.read().decode())
            return data["choices"][0]["message"]["content"]
        except urllib.error.HTTPError as e:
            if e.code not in (429, 500, 502, 503, 504) or attempt == http_retries:
                raise SystemExit(f"{url}: HTTP {e.code}: {e.read()[:500].decode(errors='replace')}") from None
        except (urllib.error.URLError, TimeoutError, ConnectionError) as e:
            if attempt == http_retries:
                raise SystemExit(f"{url}: {e}") from None
        except (KeyError, IndexError, TypeError, json.JSONDecodeError):
            raise SystemExit(f"{url}: expected an OpenAI chat completion JSON with choices[0].message.content") from None
        time.sleep(min(2.0 ** attempt, 30.0))  # back off before the next attempt
    raise AssertionError("unreachable")


def ask_pair(args, a: str, b: str, api_key: str | None) -> dict:
    """Ask one pair until the reply parses (``args.retries`` extra tries); the cache record."""
    message = MESSAGE_TEMPLATE.format(a=category_phrase(a), b=category_phrase(b))
    replies = []
    for _ in range(args.retries + 1):
        reply = chat(args.base_url, args.model, message, api_key, args.temperature, args.timeout)
        replies.append(reply)
        try:
            score = parse_score(reply)
        except ValueError as e:
            print(f"  {a} / {b}: unparsable reply ({e}); asking again", file=sys.stderr)
            continue
        return {"a": a, "b": b, "model": args.model, "score": score, "reply": reply,
                "date": datetime.date.today().isoformat()}
    raise SystemExit(f"pair {a} / {b}: no reply parsed as one number in [0, 1] after {len(replies)} tries; "
                     f"replies: {replies!r}")


def build_matrix(categories: list[str], answers: dict[tuple[str, str], dict]) -> np.ndarray:
    n = len(categories)
    A = np.eye(n, dtype=np.float64)  # (N, N), diagonal 1
    for i in range(n):
        for j in range(i + 1, n):
            A[i, j] = A[j, i] = answers[pair_key(categories[i], categories[j])]["score"]
    return A


def plot_prior(A: np.ndarray, categories: list[str], path: Path, title: str) -> None:
    """Heatmap of A with its values, beside the per-target relation variance (paper Fig. 5's x-axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gmn.data.priors import relation_variance

    n = len(categories)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(0.55 * n + 4.5, 0.45 * n + 1.5),
                                 gridspec_kw={"width_ratios": [n, 4]}, constrained_layout=True)
    im = ax.imshow(A, cmap="viridis", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(n), categories, rotation=70, ha="right", fontsize=8)
    ax.set_yticks(range(n), categories, fontsize=8)
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{A[i, j]:.2f}"[1:] if A[i, j] < 1 else "1", ha="center", va="center", fontsize=5.5,
                    color="black" if A[i, j] > 0.6 else "white")
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=[ax, bx], shrink=0.6, pad=0.01, label="A[i, j]")
    rv = relation_variance(A)
    bx.barh(range(n), rv, color="tab:orange")
    bx.set_yticks(range(n), [])
    bx.set_ylim(n - 0.5, -0.5)  # same row order as the heatmap
    bx.set_xlabel("relation variance\nvar_{j≠i} A[i, j]", fontsize=8)
    bx.tick_params(axis="x", labelsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=150)
    plt.close(fig)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vocabulary", default="ai2thor", help="vocabulary name or JSON path")
    p.add_argument("--base-url", help="OpenAI-compatible API root, e.g. https://api.openai.com/v1")
    p.add_argument("--model", required=True, help="model name sent to the endpoint and recorded in the cache")
    p.add_argument("--api-key-env", default="OPENAI_API_KEY", help="environment variable holding the API key")
    p.add_argument("--cache", type=Path, required=True, help="JSONL cache of pair answers (read, then appended)")
    p.add_argument("--out", type=Path, required=True, help="output matrix JSON")
    p.add_argument("--temperature", type=float, default=0.0)
    p.add_argument("--retries", type=int, default=2, help="extra asks of a pair whose reply does not parse")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds per HTTP request")
    p.add_argument("--offline", action="store_true", help="use cached answers only; fail if a pair is missing")
    p.add_argument("--method", default="one answer per unordered pair to the paper's prompt, "
                   "A[a,b] = A[b,a] = answer, diagonal 1", help="text stored in the output's 'method'")
    p.add_argument("--notes", default="", help="free text stored in the output's 'notes'")
    p.add_argument("--heatmap", type=Path, default=None, help="also draw the matrix as a PNG heatmap")
    args = p.parse_args(argv)

    vocab = load_vocabulary(args.vocabulary)
    cats = list(vocab.categories)
    pairs = [(cats[i], cats[j]) for i in range(len(cats)) for j in range(i + 1, len(cats))]
    answers = read_cache(args.cache, args.model)
    todo = [(a, b) for a, b in pairs if pair_key(a, b) not in answers]
    print(f"{vocab.name}: {len(pairs)} pairs, {len(pairs) - len(todo)} cached for model {args.model!r}, "
          f"{len(todo)} to ask")
    if todo and args.offline:
        raise SystemExit(f"--offline: {len(todo)} pairs have no cached answer from {args.model!r}, "
                         f"e.g. {todo[:3]}")
    if todo and not args.base_url:
        raise SystemExit("--base-url is required to ask the missing pairs (or pass --offline)")
    api_key = os.environ.get(args.api_key_env)
    for k, (a, b) in enumerate(todo, start=1):
        rec = ask_pair(args, a, b, api_key)
        append_cache(args.cache, rec)
        answers[pair_key(a, b)] = rec
        print(f"  [{k}/{len(todo)}] {a} / {b}: {rec['score']}")

    A = build_matrix(cats, answers)
    provenance = {
        "prompt": PAPER_PROMPT,
        "message_template": MESSAGE_TEMPLATE,
        "method": args.method,
        "model": args.model,
        "endpoint": args.base_url if not args.offline else None,
        "temperature": args.temperature if not args.offline else None,
        "cache": str(args.cache),
        "date": max(answers[pair_key(a, b)]["date"] for a, b in pairs) if pairs else None,
        "notes": args.notes,
    }
    save_prior(args.out, A, vocab, **provenance)
    print(f"wrote {args.out} ({len(cats)}x{len(cats)})")
    if args.heatmap:
        plot_prior(A, cats, args.heatmap, f"LLM affinity prior A ({vocab.name}, {len(cats)} categories)")
        print(f"wrote {args.heatmap}")
    return provenance


if __name__ == "__main__":
    main()
