#!/usr/bin/env bash
# Serve a local olah hub mirror on 127.0.0.1:${PORT:-8090}, offline, from outputs/hub/mirrors
# (the folder examples/push_dataset.py pushes to). Needs `make hub-mirror`. Ctrl-C stops it.
# Its logs go to $HUB/logs (olah's default, ./logs, would litter the working directory).
set -euo pipefail
PORT=${PORT:-8090}
HUB=${HUB:-outputs/hub}
mkdir -p "$HUB/mirrors" "$HUB/cache"
cat > "$HUB/olah.toml" <<TOML
[basic]
host = "127.0.0.1"
port = $PORT
repos-path = "$(realpath "$HUB/cache")"
mirrors-path = ["$(realpath "$HUB/mirrors")"]
mirror-scheme = "http"
mirror-netloc = "127.0.0.1:$PORT"
mirror-lfs-netloc = "127.0.0.1:$PORT"
[accessibility]
offline = true
TOML
exec .venv-olah/bin/olah-cli -c "$HUB/olah.toml" --log-path "$HUB/logs"
