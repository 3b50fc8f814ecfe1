"""Write the network specs of the scale benchmarks (issue: network scale).

    python examples/generate.py            # examples/rgg_100k_m2.toml, rgg_100k_m3.toml (+ .npz)

The same as ``symabs generate rgg --agents 100000 --m 2 --seed 1 --out rgg_100k_m2.toml``;
then ``symabs verify rgg_100k_m2.toml``.
"""

from pathlib import Path

from symabs.spec.generate import random_geometric, write_network

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    for m in (2, 3):
        text, arrays = random_geometric(100_000, degree=6.0, m=m, seed=1)
        for f in write_network(HERE / f"rgg_100k_m{m}.toml", text, arrays):
            print(f)
