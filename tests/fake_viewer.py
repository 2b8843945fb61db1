"""A stand-in for rerun's native viewer, for the --spawn tests: a shell script that notes how it was started,
then serves gRPC headless (the real binary's --serve-grpc) on the port it was asked to listen on."""

SCRIPT = """#!/bin/sh
echo "$$ $@" >> "{log}"
[ "$1" = "--version" ] && exec "{rerun}" --version
for a in "$@"; do case "$a" in --port=*) port="${{a#--port=}}";; esac; done
exec "{rerun}" --serve-grpc --port "$port" > /dev/null 2>&1
"""
