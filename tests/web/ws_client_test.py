#!/usr/bin/python3
"""/ws of relayrig_web against an independent, standard-conforming client:
Debian's python3-websockets, run by /usr/bin/python3, against the fixture server.

    ws_client_test.py PATH/TO/dashboard_fixture_server

Checks: greeting first; ping -> pong; broadcast scope frames reach three clients
in order with contiguous steps; a binary frame gets an error frame and the
connection stays usable; an oversized frame is closed with 1009; the server stops
on SIGTERM with clients connected. Exit 0 pass, 1 fail.
"""
import asyncio
import json
import re
import signal
import subprocess
import sys
import urllib.request

import websockets

TIMEOUT_S = 5.0


async def next_of_type(ws, wanted, limit=200):
    """The next frame of type `wanted`, skipping broadcasts (bounded)."""
    for _ in range(limit):
        frame = json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT_S))
        if frame.get("type") == wanted:
            return frame
    raise AssertionError(f"no {wanted!r} frame among {limit}")


async def scenario(port, results):
    url = f"ws://127.0.0.1:{port}/ws"

    def check(name, ok, detail=""):
        results.append((name, bool(ok)))
        print(("ok - " if ok else "not ok - ") + name + (f"\n  {detail}" if detail and not ok else ""))

    with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=TIMEOUT_S) as r:
        check("GET /api/health answers ok", json.loads(r.read())["ok"] is True)

    clients = [await websockets.connect(url, max_size=2**22) for _ in range(3)]
    try:
        hellos = [json.loads(await asyncio.wait_for(c.recv(), TIMEOUT_S)) for c in clients]
        check("each client is greeted first with hello", all(h["type"] == "hello" for h in hellos), hellos)

        await clients[0].send('{"type":"ping"}')
        pong = await next_of_type(clients[0], "pong")
        check("ping is answered with pong", pong == {"type": "pong"}, pong)

        contiguous = True
        for c in clients:
            first = await next_of_type(c, "scope")
            expected = first["first_step"] + len(first["channels"]["relay_output"])
            for _ in range(3):
                frame = await next_of_type(c, "scope")
                contiguous &= frame["first_step"] == expected
                expected = frame["first_step"] + len(frame["channels"]["relay_output"])
        check("broadcast scope frames reach every client in order, steps contiguous", contiguous)

        await clients[1].send(b"\x00\x01binary")
        error = await next_of_type(clients[1], "error")
        check("a binary frame gets an error frame naming it", "binary" in error["error"], error)
        await clients[1].send('{"type":"ping"}')
        check("the connection stays usable after it", (await next_of_type(clients[1], "pong"))["type"] == "pong")

        await clients[2].send("x" * (64 * 1024))
        code = None
        try:
            for _ in range(200):
                await asyncio.wait_for(clients[2].recv(), TIMEOUT_S)
        except websockets.ConnectionClosed as closed:
            code = closed.code
        check("an oversized frame is closed with 1009", code == 1009, f"close code {code}")
    finally:
        for c in clients[:2]:
            await c.close()


def main():
    server = subprocess.Popen([sys.argv[1], "--port", "0", "--seconds", "60"], stdout=subprocess.PIPE, text=True)
    results = []
    try:
        line = server.stdout.readline()
        match = re.search(r"127\.0\.0\.1:(\d+)/", line)
        if not match:
            print(f"not ok - fixture server did not report its port: {line!r}")
            return 1
        port = int(match.group(1))
        asyncio.run(asyncio.wait_for(scenario(port, results), 30))

        async def stop_with_client():
            ws = await websockets.connect(f"ws://127.0.0.1:{port}/ws")
            await asyncio.wait_for(ws.recv(), TIMEOUT_S)
            server.send_signal(signal.SIGTERM)
            try:
                for _ in range(1000):
                    await asyncio.wait_for(ws.recv(), TIMEOUT_S)
            except websockets.ConnectionClosed as closed:
                return closed.code
            return None

        code = asyncio.run(stop_with_client())
        results.append(("SIGTERM with a client connected closes it with 1001", code == 1001))
        print(("ok - " if code == 1001 else "not ok - ") + f"SIGTERM with a client connected closes it with 1001 (got {code})")
        server.wait(timeout=10)
        results.append(("the server exits 0 after SIGTERM", server.returncode == 0))
        print(("ok - " if server.returncode == 0 else "not ok - ") + "the server exits 0 after SIGTERM")
    except Exception as e:  # a failed step is a failed test, with its reason
        results.append(("the scenario ran to the end", False))
        print(f"not ok - the scenario ran to the end: {type(e).__name__}: {e}")
    finally:
        if server.poll() is None:
            server.kill()
            server.wait(timeout=10)
    failed = sum(1 for _, ok in results if not ok)
    print(f"{len(results) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
