"""Put results/ablation-100k/ablation.md into RESULTS.md between its ablation-100k markers:
python results/ablation-100k/into_results.py"""

from pathlib import Path

results = Path("RESULTS.md")
text = results.read_text()
start, end = "<!-- ablation-100k -->\n", "<!-- /ablation-100k -->\n"
i, j = text.index(start) + len(start), text.index(end)
table = Path("results/ablation-100k/ablation.md").read_text()
results.write_text(text[:i] + table + text[j:])
