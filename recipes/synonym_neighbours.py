"""Could the frozen text encoder snap a held-out synonym onto the training phrase it means?

    python recipes/synonym_neighbours.py                  # the phrases of the default miniowl's training
    python recipes/synonym_neighbours.py --bank catalog   # the catalog objects' training phrases only
    python recipes/synonym_neighbours.py --text-encoder paraphrase-minilm-l3-v2   # another frozen encoder (openmoo.text)

A test-time "text-side nearest neighbour" for miniowl would replace a query such as "crimson soda
can" by the training phrase all-MiniLM-L6-v2 places nearest it ("red soda can", one hopes), so the
detector reads a phrase it trained on. That can only work as far as the encoder's nearest phrase
means the queried object. This measures that ceiling on the benchmark's held-out synonyms
(``openmoo.detect.heldout.synonym_queries`` of every trainable catalog object), without the
detector: the share of synonyms whose nearest training phrase (cosine, the encoder's; for two encoders side
by side, the mean of their cosines) is one of the
queried object's own, and, word by word, the training word nearest each held-out synonym word.

The training phrases are ``training_descriptions`` of miniowl version 5's recipe (the catalog
minus held-out objects and paraphrases, the training phrasings, and with ``--bank all`` the
recipe's 2,000 procedural and 2,000 recoloured objects, generator seed 1).
"""

from __future__ import annotations

import argparse
import collections
import re

import numpy as np

from openmoo.text import BOTH, DEFAULT, L3, NAMES, parts


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bank", choices=("all", "catalog"), default="all",
                   help="training phrases to search: every phrase of the recipe, or the catalog objects' only (default all)")
    p.add_argument("--text-encoder", choices=NAMES, default=DEFAULT, help=f"the openmoo.text encoder (default {DEFAULT}, "
                   f"miniowl's so far; {L3} needs the text-l3 extra; {BOTH}: the two side by side, each half unit length)")
    p.add_argument("--show", type=int, default=12, help="print this many synonyms with their nearest phrase (default 12)")
    args = p.parse_args(argv)

    from openmoo.catalog import load_catalog
    from openmoo.detect.heldout import HELDOUT_OBJECTS, synonym_queries
    from openmoo.detect.training.scenes import training_generated_objects, training_recoloured_objects
    from openmoo.detect.training.train import training_descriptions
    from openmoo.text import TextEncoder

    cat = load_catalog()
    generated = training_generated_objects(1, 2000) + training_recoloured_objects(cat, 1, 2000) if args.bank == "all" else []
    texts, index = training_descriptions(cat, generated)
    owners = collections.defaultdict(set)
    for obj_id, ids in index.items():
        for i in ids:
            owners[i].add(obj_id)
    enc = TextEncoder.shared(args.text_encoder)
    scale = 1.0 / len(parts(args.text_encoder))  # a dot product of k unit parts is k cosines summed: printed as their mean
    bank = np.concatenate([enc.embed(texts[i:i + 512]) for i in range(0, len(texts), 512)])
    print(f"{len(texts)} training phrases ({args.bank})")

    rows = []
    for o in cat:
        if o.id in HELDOUT_OBJECTS:
            continue
        for q in synonym_queries(o):
            sims = bank @ enc.embed([q])[0] * scale
            i = int(np.argmax(sims))
            rows.append((q, texts[i], float(sims[i]), o.id in owners[i]))
    right = sum(r[3] for r in rows)
    print(f"synonyms whose nearest training phrase is the queried object's own: {right}/{len(rows)} ({100 * right / len(rows):.1f} %)")
    for q, t, s, ok in rows[: args.show]:
        print(f"  {q!r:28} -> {t!r:36} cos {s:.2f}  {'its own' if ok else 'another object'}")

    vocab = sorted({w for t in texts for w in re.findall(r"[a-z]+", t.lower())})
    words = sorted({w for q, *_ in rows for w in re.findall(r"[a-z]+", q) if w not in vocab})
    sims = enc.embed(words) @ enc.embed(vocab).T * scale
    print(f"\nheld-out synonym words and the nearest of the {len(vocab)} training words:")
    for w, s in zip(words, sims):
        top = np.argsort(-s)[:3]
        print(f"  {w:10} " + ", ".join(f"{vocab[k]} {s[k]:.2f}" for k in top))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
