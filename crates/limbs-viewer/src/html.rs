//! The self-contained HTML replay: one file holding the page, the three.js viewer bundle
//! (`web/dist/viewer.js`, built from `web/src/viewer.js` with three.js from npm and committed)
//! and the episode as JSON. It opens from disk with no network.

use crate::error::{ViewerError, ViewerResult};
use crate::replay::ReplayData;

/// The bundled viewer (three.js included), built by `npm run build` in `web/`.
pub const VIEWER_BUNDLE: &str = include_str!("../web/dist/viewer.js");

/// three.js's licence, reproduced in every page that embeds it.
pub const THREE_LICENSE: &str = include_str!("../web/dist/THREE_LICENSE");

const PAGE_HEAD: &str = r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>limbs replay</title>
<style>
  html, body { margin: 0; height: 100%; overflow: hidden; font: 13px/1.35 system-ui, sans-serif; background: #111; }
  #view { position: absolute; inset: 0 0 44px 0; width: 100%; height: calc(100% - 44px); display: block; }
  #bar { position: absolute; left: 0; right: 0; bottom: 0; height: 44px; display: flex; gap: 10px;
         align-items: center; padding: 0 12px; background: #1b1e24; color: #e8e8e8; box-sizing: border-box; }
  #scrub { flex: 1; }
  #overlay { position: absolute; top: 8px; left: 10px; margin: 0; padding: 6px 9px; color: #fff;
             background: rgba(0, 0, 0, 0.45); border-radius: 4px; font: 12px/1.4 ui-monospace, monospace;
             pointer-events: none; white-space: pre; }
  button, select { font: inherit; }
</style>
</head>
<body>
<canvas id="view"></canvas>
<pre id="overlay"></pre>
<div id="bar">
  <button id="play">play</button>
  <input id="scrub" type="range" min="0" max="0" value="0" step="1" aria-label="frame">
  <label>speed <select id="speed">
    <option value="0.25">0.25x</option><option value="0.5">0.5x</option>
    <option value="1" selected>1x</option><option value="2">2x</option><option value="4">4x</option>
  </select></label>
  <label><input id="follow" type="checkbox"> follow</label>
</div>
"#;

/// Makes `text` safe inside a `<script>` element (no `</script>` or `<!--` can close it).
fn script_safe(text: &str) -> String {
    text.replace("</", "<\\/").replace("<!--", "<\\!--")
}

/// Builds the replay page of `data`.
pub fn replay_html(data: &ReplayData) -> ViewerResult<String> {
    let json = serde_json::to_string(data).map_err(|e| ViewerError::Encode {
        format: "html",
        message: e.to_string(),
    })?;
    let mut page = String::with_capacity(PAGE_HEAD.len() + json.len() + VIEWER_BUNDLE.len() + 4096);
    page.push_str(PAGE_HEAD);
    page.push_str("<script id=\"limbs-replay\" type=\"application/json\">");
    page.push_str(&script_safe(&json));
    page.push_str("</script>\n<!-- three.js, bundled:\n");
    page.push_str(&THREE_LICENSE.replace("--", "- -"));
    page.push_str("-->\n<script>");
    page.push_str(&script_safe(VIEWER_BUNDLE));
    page.push_str("</script>\n</body>\n</html>\n");
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_content_cannot_close_its_element() {
        let s = script_safe("a</script><!-- b");
        assert!(!s.contains("</script"));
        assert!(!s.contains("<!--"));
    }

    #[test]
    fn the_page_loads_nothing_from_the_network() {
        // No dynamic imports or fetches in the bundle, no external scripts or stylesheets.
        for needle in ["import(", "fetch(", "XMLHttpRequest", "import \""] {
            assert!(!VIEWER_BUNDLE.contains(needle), "bundle contains {needle}");
        }
        assert!(!PAGE_HEAD.contains("src="));
        assert!(!PAGE_HEAD.contains("href="));
    }
}
