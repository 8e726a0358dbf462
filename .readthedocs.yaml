# Read the Docs: the site of docs/ (project.urls Documentation), built as tests/test_docs.py
# builds it, warnings failing the build.
version: 2
build:
  os: ubuntu-24.04
  tools:
    python: "3.11"
python:
  install:
    - method: pip
      path: .
      extra_requirements: [docs]
sphinx:
  configuration: docs/conf.py
  fail_on_warning: true
