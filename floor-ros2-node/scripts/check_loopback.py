#!/usr/bin/env python3
"""Watches every packet floor-ros2-node's DDS tests send, on the host's own network.

Builds the test binary `tests/loopback.rs`, runs it under strace with
FLOOR_ROS2_NODE_HOST_NET=1 (no private network namespace: the loopback-only configuration
alone has to keep the traffic on 127.0.0.1) and fails if any UDP datagram goes to an
address outside 127.0.0.0/8, if any socket joins a multicast group (IP_ADD_MEMBERSHIP) or
connects anywhere but loopback. Needs strace (`apt-get install strace`).

    python3 floor-ros2-node/scripts/check_loopback.py
"""

import collections
import json
import os
import re
import subprocess
import sys
import tempfile

SEND = re.compile(r"\b(sendto|sendmsg|sendmmsg|connect)\(")
INET = re.compile(r'sin_addr=inet_addr\("([0-9.]+)"\)')
INET6 = re.compile(r'inet_pton\(AF_INET6, "([0-9a-fA-F:.]+)"')


def test_binary():
    out = subprocess.run(
        ["cargo", "test", "-q", "-p", "floor-ros2-node", "--test", "loopback",
         "--no-run", "--message-format=json"],
        check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg.get("executable") \
                and msg["target"]["name"] == "loopback":
            return msg["executable"]
    sys.exit("check_loopback: no test binary built")


def main():
    binary = test_binary()
    with tempfile.TemporaryDirectory() as tmp:
        trace = os.path.join(tmp, "trace.txt")
        env = dict(os.environ, FLOOR_ROS2_NODE_HOST_NET="1")
        crate = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
        run = subprocess.run(
            ["strace", "-f", "-qq", "-e", "trace=sendto,sendmsg,sendmmsg,connect,setsockopt",
             "-o", trace, binary], cwd=crate, env=env, capture_output=True, text=True)
        if run.returncode != 0:
            sys.stdout.write(run.stdout)
            sys.stderr.write(run.stderr)
            sys.exit("check_loopback: the tests failed under strace")
        counts = collections.Counter()
        bad = []
        for line in open(trace, encoding="utf-8", errors="replace"):
            if "IP_ADD_MEMBERSHIP" in line or "IPV6_ADD_MEMBERSHIP" in line:
                bad.append(line.strip())
                continue
            if not SEND.search(line):
                continue
            if "AF_NETLINK" in line:
                counts["netlink (interface enumeration)"] += 1
                continue
            v4 = INET.findall(line)
            v6 = INET6.findall(line)
            if not v4 and not v6:
                counts["no address (connected or socketpair)"] += 1
                continue
            for addr in v4:
                counts["to " + addr] += 1
                if not addr.startswith("127."):
                    bad.append(line.strip())
            for addr in v6:
                counts["to " + addr] += 1
                if addr != "::1":
                    bad.append(line.strip())
    for what, n in counts.most_common():
        print(f"{n:6}  {what}")
    if bad:
        print("\n".join(bad[:20]))
        sys.exit(f"check_loopback: {len(bad)} calls left loopback or joined multicast")
    print("check_loopback: every datagram to 127.0.0.0/8, no multicast group joined")


if __name__ == "__main__":
    main()
