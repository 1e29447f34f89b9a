# Jupyter Book 1.x configuration of the course book.
# Build (as the Makefile does):  jupyter-book build . --warningiserror --nitpick --keep-going
# A private build: jupyter-book build . --path-output /tmp/<name>-book --warningiserror --nitpick --keep-going

title: "Mobile-robot perception"
author: "The course authors"
copyright: "2026"
logo: ""

# Only the pages of _toc.yml are built: the solutions (instructor sources with
# solutions and hidden tests) are also excluded explicitly, so they can never
# reach the HTML even if someone adds them to the toc by mistake.
only_build_toc_files: true
exclude_patterns:
  - _build
  - .venv
  - .git
  - .github
  - .plan
  - .ci
  - .pytest_cache
  - .ruff_cache
  - .hypothesis
  - .jupyter_cache
  - "**.ipynb_checkpoints"
  - solutions
  - solutions/**
  - lib
  - lib/**
  - tests
  - tests/**
  - scripts
  - scripts/**
  - docs
  - docs/**
  - README.md
  - CONTRIBUTING.md
  - LICENSE.md
  - "**/submitted/**"
  - "**/autograded/**"
  - "**/feedback/**"
  - "**/release/**"

# Every chapter is executed at build time; outputs are stored in jupyter-cache
# (<output>/_build/.jupyter_cache), so a rebuild with no change executes nothing.
# The student versions of the assignments are shown as they are, never executed
# (their solution cells raise NotImplementedError by design).
execute:
  execute_notebooks: cache
  allow_errors: false
  raise_on_error: true
  timeout: 300  # per cell; chapter 8 scan-matches 300 scan pairs in one cell (~40-70 s)
  run_in_temp: false
  stderr_output: error  # a warning printed by a chapter cell fails the build
  # matched by myst-nb with PurePosixPath.match (from the right, "**" is not recursive)
  exclude_patterns:
    - "exercises/*"
    - "exercises/*/*"
    - "exercises/*/*/*"
    - "solutions/*"
    - "solutions/*/*"
    - "solutions/*/*/*"

parse:
  myst_enable_extensions:
    - colon_fence
    - dollarmath
    - amsmath
    - deflist
    - substitution
  myst_dmath_double_inline: true

# Citations read "Thrun et al. [2005]" (author-year); the list is printed once, on the intro page
# (one bibliography for the whole book: no duplicate-citation warnings).
bibtex_bibfiles:
  - references.bib

# No launch buttons (Binder, JupyterHub, Colab, Thebe) and no comments: the book
# is read offline and every page must load without a single external request.
launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  deepnote_url: ""
  thebe: false

html:
  favicon: "_static/favicon.svg"  # also stops browsers asking for a missing /favicon.ico
  use_edit_page_button: false
  use_repository_button: false
  use_issues_button: false
  use_multitoc_numbering: true
  home_page_in_navbar: true
  baseurl: ""
  extra_footer: ""
  analytics:
    plausible_analytics_domain: ""
    google_analytics_id: ""
  comments:
    hypothesis: false
    utterances: false

sphinx:
  # merge `config` below into the configuration jupyter-book derives from this file
  # (html_context etc. would otherwise be replaced as a whole; lists are still replaced)
  recursive_update: true
  # _ext/ on sys.path for the book's own extensions (listed in `extensions` below)
  local_extensions:
    chapter_notebooks: _ext/
    sliced_wait: _ext/
  config:
    # The full extension list: jupyter-book's defaults WITHOUT sphinx_thebe (no live-code
    # launch buttons; in this environment it also writes `const THEBE_JS_URL` twice into
    # every page, an uncaught SyntaxError in the browser) and without intersphinx (no
    # inventories to fetch from the network), plus the bibliography and
    # sphinx-mathjax-offline, which copies MathJax 3 into _static/mathjax and points
    # mathjax_path at it: math is typeset without a CDN.
    extensions:
      - sphinx_togglebutton
      - sphinx_copybutton
      - myst_nb
      - jupyter_book
      - sphinx_comments
      - sphinx_external_toc
      - sphinx_design
      - sphinx_book_theme
      - sphinxcontrib.bibtex
      - sphinx.ext.mathjax
      - sphinx-mathjax-offline
      # each chapter also as a notebook (.ipynb in the download button): _ext/chapter_notebooks.py
      - chapter_notebooks
      # the chapters' execution waits for each kernel reply in slices of 1 s: _ext/sliced_wait.py
      - sliced_wait
    # (jupyter-book passes only bibtex_bibfiles through from the top level)
    bibtex_reference_style: author_year
    bibtex_default_style: plain
    # Do not let myst-nb add require.js and the ipywidgets html-manager from a CDN:
    # widget cells keep no rendered output in the book, a static figure stands in.
    nb_ipywidgets_js: {}
    # text/markdown outputs (tables built by code cells) are parsed as MyST, with tables
    nb_render_markdown_format: myst
    html_context:
      # pydata-sphinx-theme reads the colour mode from the template context; left
      # empty, the theme logs "Got invalid theme mode" as a console error on every page.
      # "auto": the page follows the reader's system setting (light or dark).
      default_mode: auto
    html_theme_options:
      # pydata-sphinx-theme 0.17.1 fills in navbar_persistent = [search-button-field]
      # whenever the user's options lack the key, ignoring sphinx-book-theme's empty
      # value in its theme.conf. The theme then renders its own header bar, whose
      # hidden ☰ button comes first in the page: both themes' scripts bind the sidebar
      # toggles to that first `.primary-toggle` (document.querySelector), so the ☰ and
      # the contents button the reader sees do nothing. Setting the key keeps the
      # header out (tests/test_browser.py taps the buttons at 390, 768 and 1280 px).
      navbar_persistent: []
