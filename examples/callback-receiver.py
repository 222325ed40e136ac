"""A callback receiver for trying callbacks on one machine: listens on
HOST:PORT (the first argument), checks each delivery's Bpu-Ssp-Signature
with the secret in BPU_SSP_CALLBACK_SECRET, answers 200 to a signed one and
400 to any other, and exits after the first signed delivery, printing the
job's id and status. Only the standard library: python3 examples/callback-receiver.py 127.0.0.1:8090
"""

import json
import os
import sys
from http.server import BaseHTTPRequestHandler, HTTPServer

import hashlib, hmac, time

def verify(secret: bytes, header: str, body: bytes, tolerance_s: int = 300) -> bool:
    """True if `header` (Bpu-Ssp-Signature) signs `body` with `secret` and is recent."""
    fields = dict(part.split("=", 1) for part in header.split(",") if "=" in part)
    t, v1 = fields.get("t", ""), fields.get("v1", "")
    if not t.isdigit() or abs(time.time() - int(t)) > tolerance_s:
        return False  # missing or stale: refuse it (answer 400, not 2xx)
    expected = hmac.new(secret, t.encode() + b"." + body, hashlib.sha256).hexdigest()
    return hmac.compare_digest(expected, v1)


class Receiver(BaseHTTPRequestHandler):
    delivered = None

    def do_POST(self):
        # The raw body, before parsing it: the signature is over its bytes.
        body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
        signed = verify(SECRET, self.headers.get("Bpu-Ssp-Signature", ""), body)
        self.send_response(200 if signed else 400)
        self.end_headers()
        if signed:
            job = json.loads(body)
            Receiver.delivered = f"received job {job['id']}: {job['status']}, signature valid"

    def log_message(self, *args):
        pass  # one line at the end, not one a request


if __name__ == "__main__":
    SECRET = os.environ["BPU_SSP_CALLBACK_SECRET"].encode()
    host, port = sys.argv[1].rsplit(":", 1)
    server = HTTPServer((host, int(port)), Receiver)
    while Receiver.delivered is None:
        server.handle_request()
    print(Receiver.delivered, flush=True)
