"""Every page of the built book loads in a real browser with no network.

Chromium (Debian's /usr/bin/chromium, driven by the Python playwright package) loads
each page from a local HTTP server on 127.0.0.1. Any request to another host is
aborted and reported, so the test also proves that the book reads offline. Each page
must load without a failed request, without an HTTP error, without a console error,
with every image decoded and, where the page has math, with the math typeset by the
MathJax copy inside the build.

The book is also read as a person would read it, at a phone's (390 px), a tablet's
(768 px) and a desktop's (1280 px) window width: the menu, contents and search buttons
are tapped or clicked and the sidebars measured; every page's text is scanned for TeX
that was not typeset; display equations and code are measured against the text column;
every figure is checked for legible labels (from its PNG's resolution, its smallest font
and its shown width), alt text, a link to its full-size image and its dark-theme look.

The book is built once per session by :mod:`book_helpers` (shared with test_book.py).
Without chromium the tests are skipped, except in CI (``CI`` set), where they fail.
``BOOK_CHROMIUM`` names another browser binary (default Debian's /usr/bin/chromium).
``BOOK_HTML`` points the tests at an existing build's ``_build/html`` instead of building
the book (for working on the tests; the full suite always builds).
"""

from __future__ import annotations

import functools
import http.server
import os
import sys
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from urllib.parse import urlsplit

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import book_helpers as bh  # noqa: E402

pytestmark = pytest.mark.slow

CHROMIUM = Path(os.environ.get("BOOK_CHROMIUM", "/usr/bin/chromium"))  # Debian's package
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TIMEOUT_MS = 60_000  # generous: a slow CI machine typesets the math of a long chapter


def _no_browser(reason: str) -> None:
    message = f"{reason}; install it with `apt-get install chromium` (see .ci/run)"
    if os.environ.get("CI"):
        pytest.fail(f"CI is set but the browser test cannot run: {message}")
    pytest.skip(message)


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


def html_root() -> Path:
    """The HTML to test: the session's build, or ``BOOK_HTML`` (an existing build's html/)."""
    if os.environ.get("BOOK_HTML"):
        return Path(os.environ["BOOK_HTML"]).resolve()
    book = bh.get_book()
    if book.first.returncode != 0 or not (book.html / "index.html").exists():
        pytest.fail(f"the book did not build; end of the log:\n{book.first.tail()}")
    return book.html


@pytest.fixture(scope="session")
def site() -> Iterator[str]:
    """The built HTML served on 127.0.0.1 (a free port) by a threaded http.server."""
    handler = functools.partial(QuietHandler, directory=str(html_root()))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    # Module scope, not session: while a sync_playwright() block is open its asyncio loop
    # counts as running in this thread, and a later module's own sync_playwright() (or any
    # sync API) then refuses to start ("Sync API inside the asyncio loop").
    if not CHROMIUM.exists():
        _no_browser(f"{CHROMIUM} is not installed")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:  # pragma: no cover - pinned in pyproject.toml
        _no_browser("the playwright package is not installed")
    with sync_playwright() as pw:
        chromium = pw.chromium.launch(
            executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS
        )
        try:
            yield chromium
        finally:
            chromium.close()


def pages_to_load() -> list[str]:
    """The toc pages plus Sphinx's own pages, as paths relative to the HTML root."""
    return [f"{p}.html" for p in bh.toc_files(bh.ROOT)] + ["genindex.html", "search.html"]


def test_the_list_of_pages_covers_the_whole_build(site: str) -> None:
    root = html_root()
    built = {str(p.relative_to(root)) for p in bh.html_pages(root) if not bh.is_redirect(p)}
    assert built == set(pages_to_load()), (
        f"pages built but not loaded: {sorted(built - set(pages_to_load()))}; "
        f"pages expected but not built: {sorted(set(pages_to_load()) - built)}"
    )


WAIT_FOR_IMAGES = """
() => Promise.all(Array.from(document.images).map(img => {
    img.loading = "eager";
    return img.complete ? null : new Promise(done => {
        img.addEventListener("load", done); img.addEventListener("error", done);
    });
}))
"""

BROKEN_IMAGES = """
() => Array.from(document.images)
    .filter(img => !(img.complete && img.naturalWidth > 0))
    .map(img => img.getAttribute("src"))
"""

MATH_COUNT = "() => document.querySelectorAll('span.math, div.math').length"

TYPESET = """
async () => {
    if (!window.MathJax || !MathJax.startup || !MathJax.startup.promise) return -1;
    await MathJax.startup.promise;
    return document.querySelectorAll('mjx-container').length;
}
"""


@pytest.mark.parametrize("page", pages_to_load())
def test_page_loads_offline_without_errors(browser, site: str, page: str) -> None:
    problems: list[str] = []
    context = browser.new_context()
    host = urlsplit(site).netloc

    def route(request_route, request) -> None:
        if urlsplit(request.url).netloc == host or request.url.startswith(("data:", "blob:")):
            request_route.continue_()
        else:
            problems.append(f"request outside the book: {request.url}")
            request_route.abort()

    context.route("**/*", route)
    tab = context.new_page()
    tab.set_default_timeout(TIMEOUT_MS)
    tab.on("requestfailed", lambda r: problems.append(f"failed request {r.url}: {r.failure}"))
    tab.on(
        "response",
        lambda r: problems.append(f"HTTP {r.status} for {r.url}") if r.status >= 400 else None,
    )
    tab.on(
        "console",
        lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None,
    )
    tab.on("pageerror", lambda e: problems.append(f"uncaught exception: {e}"))
    try:
        tab.goto(f"{site}/{page}", wait_until="load")
        tab.evaluate(WAIT_FOR_IMAGES)
        broken = tab.evaluate(BROKEN_IMAGES)
        problems += [f"image not loaded: {src}" for src in broken]
        n_math = tab.evaluate(MATH_COUNT)
        if n_math:
            typeset = tab.evaluate(TYPESET)
            if typeset < 0:
                problems.append(f"{n_math} math elements but MathJax never started")
            elif typeset < n_math:
                problems.append(f"{n_math} math elements but only {typeset} typeset by MathJax")
            errors = tab.locator("mjx-merror").count()
            if errors:
                problems.append(f"{errors} MathJax errors (bad TeX) on the page")
        tab.wait_for_load_state("networkidle")
    finally:
        context.close()
    assert not problems, f"{page}:\n" + "\n".join(problems)


def test_chapter_math_is_typeset(browser, site: str) -> None:
    """The chapters have formulas, so the math check of the test above is not vacuous."""
    chapters = [p for p in bh.toc_files(bh.ROOT) if p.startswith("chapters/")]
    assert chapters
    context = browser.new_context()
    try:
        tab = context.new_page()
        tab.set_default_timeout(TIMEOUT_MS)
        with_math = 0
        for page in chapters:
            tab.goto(f"{site}/{page}.html", wait_until="load")
            if tab.evaluate(MATH_COUNT) > 0:
                with_math += 1
                assert tab.evaluate(TYPESET) > 0, f"{page}: MathJax typeset nothing"
        assert with_math, "no chapter page has math: the math checks test nothing"
    finally:
        context.close()


# =========================================================================== the reader's route
#: window widths a reader uses: a phone, a tablet (both by touch) and a desktop (mouse)
WIDTHS = {390: (844, True), 768: (1024, True), 1280: (900, False)}
#: the theme shows the primary sidebar beside the text from this width on
WIDE_PX = 992
#: a chapter page (it has a page table of contents, figures and math)
NAV_PAGE = "chapters/01_sensors.html"
#: how long the page may take to react to a tap (a bound for waiting, not a timed check)
REACT_MS = 15_000

#: true if the element matched by `sel` is visible inside the window and not covered
ON_SCREEN = """
(sel) => {
    const e = document.querySelector(sel);
    if (!e || !e.checkVisibility({visibilityProperty: true, opacityProperty: true})) {
        return false;
    }
    const r = e.getBoundingClientRect();
    if (r.width < 50 || r.height < 10) return false;
    if (r.left < -1 || r.right > window.innerWidth + 1) return false;
    const x = r.left + Math.min(r.width / 2, 40), y = Math.max(r.top, 0) + 10;
    const hit = document.elementFromPoint(x, Math.min(y, window.innerHeight - 1));
    return !!hit && (e.contains(hit) || hit.contains(e) || !!hit.closest("dialog[open]"));
}
"""


def reader_tab(browser, site: str, page: str, width: int, **options):
    """A page opened in a fresh context of the given window width (touch below desktop)."""
    height, touch = WIDTHS.get(width, (900, False))
    context = browser.new_context(
        viewport={"width": width, "height": height}, has_touch=touch, is_mobile=touch, **options
    )
    tab = context.new_page()
    tab.set_default_timeout(TIMEOUT_MS)
    tab.goto(f"{site}/{page}", wait_until="load")
    return context, tab, touch


def press(tab, locator, touch: bool) -> None:
    """Tap (touch screens) or click the element, as a person would."""
    if touch:
        locator.tap()
    else:
        locator.click()


def on_screen(tab, selector: str) -> bool:
    return bool(tab.evaluate(ON_SCREEN, selector))


def wait_on_screen(tab, selector: str, shown: bool) -> bool:
    """Wait (at most REACT_MS) until the element is (not) on screen; return whether it came."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        tab.wait_for_function(
            f"(sel) => ({ON_SCREEN})(sel) === {str(shown).lower()}", arg=selector, timeout=REACT_MS
        )
    except PlaywrightTimeout:
        return False
    return True


def one_visible(tab, selector: str, what: str):
    button = tab.locator(f"{selector}:visible")
    assert button.count() >= 1, f"no visible {what} ({selector})"
    return button.first


def tap_outside(tab, touch: bool, width: int, side: str) -> None:
    """Tap the dimmed page beside an open side panel, near the window's ``side`` edge."""
    height = WIDTHS[width][0]
    x = width - 8 if side == "right" else 8
    if touch:
        tab.touchscreen.tap(x, height // 2)
    else:
        tab.mouse.click(x, height // 2)


@pytest.mark.parametrize("width", sorted(WIDTHS))
def test_menu_button_opens_and_closes_the_chapter_list(browser, site: str, width: int) -> None:
    context, tab, touch = reader_tab(browser, site, NAV_PAGE, width)
    toc = "nav.bd-links"  # the list of chapters, in the sidebar or in its dialog
    try:
        button = one_visible(tab, "button.primary-toggle", "menu button (☰)")
        if width >= WIDE_PX:
            assert on_screen(tab, toc), f"{width} px: the chapter list is not shown beside the text"
            press(tab, button, touch)
            assert wait_on_screen(tab, toc, False), f"{width} px: ☰ does not hide the sidebar"
            press(tab, one_visible(tab, "button.primary-toggle", "menu button (☰)"), touch)
            assert wait_on_screen(tab, toc, True), f"{width} px: ☰ does not show the sidebar again"
        else:
            assert not on_screen(tab, toc), f"{width} px: the sidebar covers the page on arrival"
            press(tab, button, touch)
            assert wait_on_screen(tab, toc, True), (
                f"{width} px: tapping ☰ does not open the chapter list: it stays at "
                f"{tab.evaluate(BOX, toc)}"
            )
            tap_outside(tab, touch, width, "right")
            assert wait_on_screen(tab, toc, False), (
                f"{width} px: tapping beside it does not close it"
            )
    finally:
        context.close()


BOX = """(sel) => { const r = document.querySelector(sel).getBoundingClientRect();
    return `x=${Math.round(r.x)} width=${Math.round(r.width)}`; }"""


def test_contents_button_opens_and_closes_the_page_contents(browser, site: str) -> None:
    """At every width: shown beside the text, or opened and closed by the contents button."""
    contents = "#pst-page-toc-nav"
    problems = []
    for width in sorted(WIDTHS):
        context, tab, touch = reader_tab(browser, site, NAV_PAGE, width)
        try:
            if on_screen(tab, contents):  # beside the text (wide windows)
                if width < WIDE_PX:
                    problems.append(f"{width} px: the page contents cover the text on arrival")
                continue
            press(tab, one_visible(tab, "button.secondary-toggle", "contents button"), touch)
            if not wait_on_screen(tab, contents, True):
                problems.append(
                    f"{width} px: the contents button does not open the page contents "
                    f"({tab.evaluate(BOX, contents)})"
                )
                continue
            tap_outside(tab, touch, width, "left")
            if not wait_on_screen(tab, contents, False):
                problems.append(f"{width} px: tapping beside the page contents does not close them")
        finally:
            context.close()
    assert not problems, "\n".join(problems)


def test_search_opens_by_tap_at_every_width_and_shows_once(browser, site: str) -> None:
    """A reader taps the contents button, closes the panel, then taps search."""
    problems = []
    for width in sorted(WIDTHS):
        context, tab, touch = reader_tab(browser, site, NAV_PAGE, width)
        try:
            shown = tab.locator("button.search-button__button:visible").count()
            header = tab.evaluate(
                "() => { const h = document.querySelector('#pst-header');"
                " return h ? h.getBoundingClientRect().height : 0; }"
            )
            if shown != 1 or header > 0:
                problems.append(
                    f"{width} px: {shown} search buttons on screen, theme header strip "
                    f"{header:.0f} px high (one search button, no extra header)"
                )
            secondary = tab.locator("button.secondary-toggle:visible")
            if secondary.count() and not on_screen(tab, "#pst-page-toc-nav"):
                press(tab, secondary.first, touch)
                wait_on_screen(tab, "#pst-page-toc-nav", True)
                tap_outside(tab, touch, width, "left")
                wait_on_screen(tab, "#pst-page-toc-nav", False)
            button = one_visible(tab, "button.search-button__button", "search button")
            try:
                press(tab, button, touch)
            except Exception as exc:  # covered by something (e.g. a tooltip that stayed)
                problems.append(f"{width} px: the search button cannot be tapped: {exc!s:.300}")
                continue
            if not wait_on_screen(tab, "#pst-search-dialog input[name=q]", True):
                problems.append(f"{width} px: search does not open")
                continue
            tab.keyboard.type("odometry")
            tab.keyboard.press("Enter")
            tab.wait_for_url("**/search.html?q=odometry*", timeout=REACT_MS)
        finally:
            context.close()
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------- measuring pages
#: every page's text outside code and math, scanned for TeX that MathJax did not typeset;
#: display equations, code blocks and images measured against the text column
MEASURE = r"""
async () => {
    if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
        await MathJax.startup.promise;
    }
    await Promise.all(Array.from(document.images).map(img => {
        img.loading = "eager";
        return img.complete ? null : new Promise(done => {
            img.addEventListener("load", done); img.addEventListener("error", done);
        });
    }));
    // a reader may open every hidden code cell ("Show code cell source"): measure it too
    document.querySelectorAll("details").forEach(d => { d.open = true; });
    const article = document.querySelector("article.bd-article") || document.body;
    const skip = "pre, code, kbd, samp, script, style, mjx-container, .math, .MathJax, " +
                 "math, .highlight, textarea, .headerlink";
    const walker = document.createTreeWalker(article, NodeFilter.SHOW_TEXT);
    const rawTex = [];
    const texRe = /\\[A-Za-z]+|\\[()\[\]{}]|\$/g;
    for (let node = walker.nextNode(); node; node = walker.nextNode()) {
        if (node.parentElement.closest(skip)) continue;
        const text = node.textContent;
        for (const m of text.matchAll(texRe)) {
            const at = m.index;
            rawTex.push(text.slice(Math.max(0, at - 40), at + 40).replace(/\s+/g, " "));
        }
    }
    const texOf = new Map();  // MathJax keeps the TeX source of every typeset formula
    if (window.MathJax && MathJax.startup && MathJax.startup.document) {
        for (const item of MathJax.startup.document.math) {
            texOf.set(item.typesetRoot, item.math);
        }
    }
    const equations = Array.from(article.querySelectorAll("div.math")).map(div => {
        const math = div.querySelector("mjx-container > mjx-math") || div.querySelector("mjx-math");
        const container = div.querySelector("mjx-container");
        const style = getComputedStyle(div);
        return {
            tex: (texOf.get(container) || div.textContent).replace(/\s+/g, " ").slice(0, 90),
            width: math ? math.getBoundingClientRect().width : 0,
            column: div.clientWidth,
            overflowX: style.overflowX,
            cue: style.backgroundImage,
            id: div.id || (div.closest("[id]") || {}).id || "",
        };
    });
    const code = Array.from(article.querySelectorAll("pre")).map(pre => {
        const lines = pre.textContent.split("\n");
        const longest = lines.reduce((a, b) => (b.length > a.length ? b : a), "");
        return {
            output: !!pre.closest(".cell_output, .output"),
            scroll: pre.scrollWidth, client: pre.clientWidth, longest: longest.slice(0, 120),
            chars: longest.length,
        };
    });
    const images = Array.from(article.querySelectorAll("img")).map(img => {
        const link = img.closest("a");
        return {
            src: img.currentSrc || img.src, alt: img.getAttribute("alt") || "",
            natural: img.naturalWidth, shown: img.getBoundingClientRect().width,
            link: link ? link.href : "", cell: !!img.closest(".cell_output"),
            fullWidth: !!img.closest(".tag_full-width, .full-width"),
            caption: ((img.closest("figure") || {}).textContent || "").trim().slice(0, 60),
        };
    });
    const doc = document.scrollingElement;
    return {rawTex, equations, code, images,
            pageScroll: doc.scrollWidth, window: window.innerWidth};
}
"""

_MEASURED: dict[tuple[int, str], dict] = {}


def measured(browser, site: str, page: str, width: int) -> dict:
    """The measurements of MEASURE for a page at a window width (each page loaded once)."""
    key = (width, page)
    if key not in _MEASURED:
        context = browser.new_context(viewport={"width": width, "height": 900})
        try:
            tab = context.new_page()
            tab.set_default_timeout(TIMEOUT_MS)
            tab.goto(f"{site}/{page}", wait_until="load")
            _MEASURED[key] = tab.evaluate(MEASURE)
        finally:
            context.close()
    return _MEASURED[key]


def where(item: dict) -> str:
    return item.get("id") or item.get("caption") or item.get("src", "")[-60:]


def listed(page: str, found: list, total: int, what: str, lines: Iterable[str]) -> str:
    """A failure message: ``len(found)`` of ``total`` items of ``page`` are ``what``, then
    ``lines``, one per item shown."""
    return f"{page}: {len(found)} of {total} {what}:\n" + "\n".join(lines)


@pytest.mark.parametrize("page", pages_to_load())
def test_page_text_shows_no_raw_tex(browser, site: str, page: str) -> None:
    found = measured(browser, site, page, 1280)["rawTex"]
    assert not found, f"{page}: TeX or a stray $ in the text (not typeset):\n" + "\n".join(
        f"  …{snippet}…" for snippet in found[:15]
    )


@pytest.mark.parametrize("page", pages_to_load())
def test_display_equations_fit_the_text_column_at_1280px(browser, site: str, page: str) -> None:
    eqs = measured(browser, site, page, 1280)["equations"]
    wide = [e for e in eqs if e["width"] > e["column"] + 1]
    shown = (f"  {e['width']:.0f} px > {e['column']} px: {e['tex'] or where(e)}" for e in wide)
    assert not wide, listed(
        page, wide, len(eqs), "display equations are wider than the column", shown
    )


@pytest.mark.parametrize("page", pages_to_load())
def test_wide_equations_scroll_in_their_own_box_on_a_phone(browser, site: str, page: str) -> None:
    m = measured(browser, site, page, 390)
    problems = [
        f"  {e['width']:.0f} px in {e['column']} px, overflow-x {e['overflowX']}, "
        f"no scroll cue: {e['tex'] or where(e)}"
        for e in m["equations"]
        if e["width"] > e["column"] + 1
        and (e["overflowX"] not in ("auto", "scroll") or "gradient" not in e["cue"])
    ]
    if m["pageScroll"] > m["window"] + 1:
        problems.append(f"  the whole page scrolls sideways: {m['pageScroll']} px in {m['window']}")
    assert not problems, f"{page} at 390 px:\n" + "\n".join(problems)


@pytest.mark.parametrize("page", pages_to_load())
def test_code_and_outputs_fit_the_text_column_at_1280px(browser, site: str, page: str) -> None:
    blocks = measured(browser, site, page, 1280)["code"]
    wide = [b for b in blocks if b["scroll"] > b["client"] + 1]
    shown = (
        f"  {'output' if b['output'] else 'code'} ({b['chars']} chars): {b['longest']}"
        for b in wide[:20]
    )
    assert not wide, listed(page, wide, len(blocks), "code blocks need sideways scrolling", shown)


def png_facts(path: Path) -> tuple[float | None, dict[str, str]]:
    """(dpi from the pHYs chunk or None, the tEXt chunks) of a PNG file."""
    import struct

    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return None, {}
    dpi, texts, pos = None, {}, 8
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"pHYs" and length == 9:
            ppx, _ppy, unit = struct.unpack(">IIB", body)
            dpi = ppx * 0.0254 if unit == 1 else None
        elif kind == b"tEXt" and b"\x00" in body:
            key, value = body.split(b"\x00", 1)
            texts[key.decode("latin-1")] = value.decode("latin-1")
        elif kind == b"IEND":
            break
        pos += 12 + length
    return dpi, texts


def local_file(site: str, url: str) -> Path:
    return html_root() / urlsplit(url).path.lstrip("/")


#: the smallest label must be at least this tall on screen, in CSS px (10 pt at 0.9 px/pt)
MIN_LABEL_PX = 9.0


@pytest.mark.parametrize("page", pages_to_load())
def test_figures_are_legible_at_1280px(browser, site: str, page: str) -> None:
    from robotsense.plotting import MIN_FONT_KEY

    problems = []
    images = [i for i in measured(browser, site, page, 1280)["images"] if i["cell"]]
    for img in images:
        path = local_file(site, img["src"])
        if path.suffix.lower() != ".png":
            continue
        dpi, texts = png_facts(path)
        if dpi is None or img["natural"] == 0:
            problems.append(f"  no resolution recorded: {where(img)}")
            continue
        px_per_pt = img["shown"] / img["natural"] * dpi / 72
        if MIN_FONT_KEY not in texts:
            problems.append(
                f"  {px_per_pt:.2f} px/pt, not drawn in the book's style "
                f"(robotsense.plotting.use_book_style): {where(img)}"
            )
            continue
        smallest = float(texts[MIN_FONT_KEY]) * px_per_pt
        if px_per_pt < MIN_LABEL_PX / 10 or smallest < MIN_LABEL_PX:
            problems.append(
                f"  smallest text {smallest:.1f} px ({texts[MIN_FONT_KEY]} pt at "
                f"{px_per_pt:.2f} px/pt): {where(img)}"
            )
    assert not problems, listed(page, problems, len(images), "figures", problems)


@pytest.mark.parametrize("page", pages_to_load())
def test_figures_have_alt_text_and_open_larger(browser, site: str, page: str) -> None:
    problems = []
    images = [i for i in measured(browser, site, page, 1280)["images"] if i["cell"]]
    for img in images:
        alt = img["alt"].strip()
        if len(alt.split()) < 4 or "/" in alt or alt.lower().endswith((".png", ".svg")):
            problems.append(f"  alt text {alt[:70]!r} does not say what it shows: {where(img)}")
        if not (img["fullWidth"] or img["link"].split("?")[0] == img["src"].split("?")[0]):
            problems.append(f"  neither full-width nor a link to the full-size image: {where(img)}")
    assert not problems, f"{page}: {len(problems)} problems in {len(images)} figures:\n" + (
        "\n".join(problems)
    )


@pytest.mark.parametrize("scheme", ["light", "dark"])
def test_theme_follows_the_system_setting_and_figures_suit_it(
    browser, site: str, scheme: str
) -> None:
    context, tab, _ = reader_tab(browser, site, NAV_PAGE, 1280, color_scheme=scheme)
    try:
        theme = tab.evaluate("() => document.documentElement.dataset.theme")
        assert theme == scheme, f"system setting {scheme}, page theme {theme}"
        filters = tab.evaluate(
            "() => Array.from(document.querySelectorAll('.cell_output img'))"
            ".map(i => getComputedStyle(i).filter)"
        )
        assert filters, f"{NAV_PAGE} has no figure"
        if scheme == "dark":
            bad = [f for f in filters if "invert" not in f]
            assert not bad, f"dark theme: {len(bad)} figures not shown as a dark variant: {bad[:3]}"
        else:
            assert set(filters) == {"none"}, f"light theme: figures are filtered: {set(filters)}"
    finally:
        context.close()
