"""The example plugin (gs-pi, examples/gspi, found by its entry point) in the dashboard, in a real browser
against a real server: listed among the controllers, selected, its own tunables in a form of their own
(the declared units and ranges), sent to the server and refused by it when out of range; the shared
tunables it does not read disabled with the reason."""

from __future__ import annotations

from conftest import require_example_plugin

require_example_plugin()

from test_dashboard import dashboard, http_json, wait_for  # noqa: E402  # skips without a browser


def test_gs_pi_is_listed_selected_and_tuned_from_the_page() -> None:
    with dashboard() as d:
        _, listing = http_json(d.url + "/api/controllers")
        gs = next(c for c in listing["controllers"] if c["name"] == "gs-pi")
        wait_for(lambda: d.js("[...document.querySelectorAll('#in-mode option')].map(o => o.value)")[-1]
                 == "gs-pi", 30, "gs-pi among the controllers")  # fmt: skip
        assert d.js("document.querySelector('#in-recover-mode option[value=\"gs-pi\"]').textContent") == (
            "gs-pi (plugin)"
        )
        assert d.page.locator("#f-plugin-tuning").is_hidden()  # robust has no tunables of its own
        d.page.select_option("#in-mode", "gs-pi")
        d.page.dispatch_event("#f-mode button[type=submit]", "click")
        wait_for(lambda: d.state()["mode"] == "gs-pi", 60, "gs-pi on the server")
        wait_for(lambda: "gs-pi" in (d.page.text_content("#st-mode") or ""), 60, "gs-pi in the status bar")
        form = d.page.locator("#f-plugin-tuning")
        wait_for(lambda: form.is_visible(), 60, "the plugin's tunables")
        assert "gs-pi: its own tunables" in (d.page.text_content("#plugin-tuning-legend") or "")
        inputs = d.js(
            "[...document.querySelectorAll('#plugin-fields input')].map(e => [e.name, e.min, e.max])"
        )
        assert inputs == [[t["name"], f"{t['min']:g}", f"{t['max']:g}"] for t in gs["tunables"]]
        units = d.js("[...document.querySelectorAll('#plugin-fields .unit')].map(e => e.textContent)")
        assert units == ["s", "s", "N/µm", "s"]
        wait_for(lambda: d.page.input_value("#plugin-fields input[name=tcl_s]") == "0.02", 30,
                 "the server's value of tcl_s")  # fmt: skip
        # the shared tunables gs-pi does not read: disabled, with the reason
        assert d.js("document.getElementById('in-lam').disabled") is True
        assert "gs-pi does not use it" in d.js("document.getElementById('in-lam').title")
        # sent to its tuning path
        d.page.fill("#plugin-fields input[name=tcl_s]", "0.03")
        d.page.dispatch_event("#f-plugin-tuning button[type=submit]", "click")
        wait_for(lambda: d.state()["controller_tuning"]["tcl_s"] == 0.03, 60, "tcl_s on the server")
        wait_for(lambda: "applied" in d.js("document.getElementById('err-plugin-tuning').textContent"), 60,
                 "the form's answer")  # fmt: skip
        # refused by the server (the page's own check off): its words, the field named, nothing changed
        d.js("window.millforce.validateClient = false")
        d.page.fill("#plugin-fields input[name=tcl_s]", "5")
        d.page.dispatch_event("#f-plugin-tuning button[type=submit]", "click")
        wait_for(lambda: "422" in d.js("document.getElementById('err-plugin-tuning').textContent"), 60,
                 "the server's refusal")  # fmt: skip
        text = d.js("document.getElementById('err-plugin-tuning').textContent")
        assert "tcl_s" in text and "[0.002, 1]" in text
        assert d.state()["controller_tuning"]["tcl_s"] == 0.03
        assert all("422" in e for e in d.console_errors), d.console_errors
