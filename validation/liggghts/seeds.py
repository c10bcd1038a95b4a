#!/usr/bin/python3
"""Write N primes > START, one a line: the insertion seeds of in.discharge
(LIGGGHTS 3.8 accepts only prime seeds > 10000).

Usage: /usr/bin/python3 seeds.py N [START] > seeds.txt
"""
import sys


def is_prime(n):
    if n < 2 or n % 2 == 0:
        return n == 2
    f = 3
    while f * f <= n:
        if n % f == 0:
            return False
        f += 2
    return True


n = int(sys.argv[1])
p = int(sys.argv[2]) if len(sys.argv) > 2 else 86028157
out = []
while len(out) < n:
    p += 1
    if is_prime(p):
        out.append(p)
sys.stdout.write("".join(f"{q}\n" for q in out))
