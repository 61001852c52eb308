extends: S1
name: bad_type
timing: {duration: long}
