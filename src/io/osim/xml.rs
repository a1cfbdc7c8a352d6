//! Small helpers over `roxmltree` that name every element by its path in the model (sets by
//! their tag, other elements by tag and name), e.g.
//! `BodySet/objects/Body[r_humerus]/WrapObjectSet/objects/WrapTorus[x]`.

use roxmltree::Node;

/// The path of an element below `<Model>`: each step `Tag` or `Tag[name]`.
pub fn path_of(n: Node) -> String {
    let mut steps = Vec::new();
    let mut cur = Some(n);
    while let Some(e) = cur {
        if !e.is_element() || e.has_tag_name("Model") || e.has_tag_name("OpenSimDocument") {
            break;
        }
        let tag = e.tag_name().name();
        // Sets are named by their tag alone (`BodySet/objects/Body[r_humerus]`).
        steps.push(match e.attribute("name") {
            Some(name) if !tag.ends_with("Set") => format!("{tag}[{name}]"),
            _ => tag.to_string(),
        });
        cur = e.parent();
    }
    steps.reverse();
    if steps.is_empty() {
        "Model".into()
    } else {
        steps.join("/")
    }
}

/// The element children of `n`.
pub fn elements<'a, 'i>(n: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    n.children().filter(|c| c.is_element())
}

/// The first child element called `tag`.
pub fn child<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    elements(n).find(|c| c.has_tag_name(tag))
}

/// The text of child `tag`, trimmed (`None` when absent).
pub fn text<'a>(n: Node<'a, '_>, tag: &str) -> Option<&'a str> {
    child(n, tag).map(|c| c.text().unwrap_or("").trim())
}

/// The objects of a set: `<XSet><objects>…</objects></XSet>` (or the set's own children).
pub fn objects<'a, 'i>(set: Option<Node<'a, 'i>>) -> Vec<Node<'a, 'i>> {
    match set {
        None => Vec::new(),
        Some(s) => match child(s, "objects") {
            Some(o) => elements(o).collect(),
            None => Vec::new(),
        },
    }
}

/// The name attribute (empty when absent).
pub fn name<'a>(n: Node<'a, '_>) -> &'a str {
    n.attribute("name").unwrap_or("")
}
