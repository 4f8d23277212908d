"""The generated section of a docs page: the lines between two marker comments, rewritten by
the scripts that regenerate a page's tables (examples/figure_eight_rl.py,
examples/traffic_aware_distill.py); the rest of the page is left as it is."""
import sys


def replace_generated(doc, begin, end, lines):
    """Replaces what stands between `begin` and `end` in the file `doc` by `lines`."""
    with open(doc) as f:
        text = f.read()
    if begin not in text or end not in text:
        sys.exit(f"{doc} lacks the generated-section markers")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(doc, "w") as f:
        f.write(head + begin + "\n" + "\n".join(lines) + "\n" + end + tail)
    print(f"updated {doc}")
