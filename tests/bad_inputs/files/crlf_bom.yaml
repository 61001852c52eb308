extends: S4
name: crlf_bom
timing: {duration: 1.0}