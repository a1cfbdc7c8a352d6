//! The XML of OpenSim files, read as OpenSim reads it, and helpers that name every element by
//! its path in the model (sets by their tag, other elements by tag and name), e.g.
//! `BodySet/objects/Body[r_humerus]/WrapObjectSet/objects/WrapTorus[x]`.
//!
//! OpenSim's reader (TinyXML) takes any non-blank run of characters as an element name, so
//! OpenSim files hold names such as `HuntCrossleyForce::ContactParametersSet` that a
//! namespace-aware parser rejects; comments and processing instructions may stand anywhere
//! and an empty element (`<curviness></curviness>`, `<curviness/>`) means "the property's
//! default". This reader accepts exactly that: elements with attributes, text (with the five
//! predefined entities and character references), CDATA, comments, processing instructions
//! and a DOCTYPE (skipped; its entities are not expanded). It parses iteratively (no
//! recursion), keeps the line of every element for error messages, and refuses nesting
//! deeper than [`MAX_DEPTH`] levels before any recursive reader sees the tree.

/// Deepest element nesting accepted (OpenSim models nest about 15 levels; the bound keeps
/// every recursive reader of the tree, e.g. nested `MultiplierFunction`s, far from the
/// stack's limit).
pub const MAX_DEPTH: usize = 256;

/// A parsed XML document: the elements in document order.
#[derive(Debug)]
pub(crate) struct Document {
    nodes: Vec<NodeData>,
}

#[derive(Debug)]
struct NodeData {
    tag: String,
    attributes: Vec<(String, String)>,
    /// The element's own text (its text and CDATA children, concatenated).
    text: String,
    children: Vec<usize>,
    parent: Option<usize>,
    /// 1-based line of the start tag.
    line: usize,
}

/// Why a text is not the XML OpenSim reads, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct XmlError {
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

impl std::fmt::Display for XmlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} at line {}", self.reason, self.line)
    }
}

/// One element of a `Document`.
#[derive(Clone, Copy, Debug)]
pub struct Node<'d> {
    doc: &'d Document,
    id: usize,
}

impl<'d> Node<'d> {
    fn data(&self) -> &'d NodeData {
        &self.doc.nodes[self.id]
    }
    /// The element name (`Body`, `HuntCrossleyForce::ContactParametersSet`).
    pub fn tag(&self) -> &'d str {
        &self.data().tag
    }
    /// Whether the element is called `tag`.
    pub(crate) fn has_tag(&self, tag: &str) -> bool {
        self.data().tag == tag
    }
    /// The value of attribute `name`.
    pub(crate) fn attribute(&self, name: &str) -> Option<&'d str> {
        self.data().attributes.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
    /// The element's own text (untrimmed).
    pub fn text(&self) -> &'d str {
        &self.data().text
    }
    /// The enclosing element (`None` for the root).
    pub fn parent(&self) -> Option<Node<'d>> {
        self.data().parent.map(|id| Node { doc: self.doc, id })
    }
    /// The 1-based line of the start tag.
    pub fn line(&self) -> usize {
        self.data().line
    }
    /// The child elements, in order.
    pub fn elements(&self) -> impl Iterator<Item = Node<'d>> + 'd {
        let doc = self.doc;
        self.data().children.iter().map(move |&id| Node { doc, id })
    }
}

impl Document {
    /// The root element.
    pub fn root(&self) -> Node<'_> {
        Node { doc: self, id: 0 }
    }

    /// Parse `text` (a leading byte-order mark is ignored).
    pub fn parse(text: &str) -> Result<Document, XmlError> {
        Parser { s: text.strip_prefix('\u{feff}').unwrap_or(text).as_bytes(), i: 0, line: 1 }.document()
    }
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
    line: usize,
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\n')
}

/// A byte that ends a name (TinyXML's rule: anything but blanks and markup delimiters).
fn ends_name(b: u8) -> bool {
    is_space(b) || matches!(b, b'/' | b'>' | b'=' | b'<' | b'"' | b'\'')
}

impl<'a> Parser<'a> {
    fn err<T>(&self, reason: impl Into<String>) -> Result<T, XmlError> {
        Err(XmlError { line: self.line, reason: reason.into() })
    }

    fn starts(&self, p: &str) -> bool {
        self.s[self.i..].starts_with(p.as_bytes())
    }

    /// Advance `k` bytes, counting lines.
    fn advance(&mut self, k: usize) {
        let end = (self.i + k).min(self.s.len());
        self.line += self.s[self.i..end].iter().filter(|&&b| b == b'\n').count();
        self.i = end;
    }

    /// Skip past `end` (which must occur), returning the bytes before it.
    fn until(&mut self, end: &str, what: &str) -> Result<&'a [u8], XmlError> {
        let start = self.i;
        match self.s[start..].windows(end.len()).position(|w| w == end.as_bytes()) {
            Some(k) => {
                self.advance(k + end.len());
                Ok(&self.s[start..start + k])
            }
            None => self.err(format!("unterminated {what}")),
        }
    }

    fn skip_space(&mut self) {
        while self.i < self.s.len() && is_space(self.s[self.i]) {
            if self.s[self.i] == b'\n' {
                self.line += 1;
            }
            self.i += 1;
        }
    }

    fn name(&mut self) -> Result<String, XmlError> {
        let start = self.i;
        while self.i < self.s.len() && !ends_name(self.s[self.i]) {
            self.i += 1;
        }
        if self.i == start {
            return self.err("expected a name");
        }
        Ok(String::from_utf8_lossy(&self.s[start..self.i]).into_owned())
    }

    /// Comments, processing instructions and a DOCTYPE at the current position (skipped);
    /// whether one was found.
    fn misc(&mut self) -> Result<bool, XmlError> {
        if self.starts("<!--") {
            self.advance(4);
            self.until("-->", "comment")?;
        } else if self.starts("<?") {
            self.advance(2);
            self.until("?>", "processing instruction")?;
        } else if self.starts("<!DOCTYPE") {
            // Skip to the matching `>`, past an internal subset in brackets.
            let mut depth = 0usize;
            while self.i < self.s.len() {
                let b = self.s[self.i];
                self.advance(1);
                match b {
                    b'[' => depth += 1,
                    b']' => depth = depth.saturating_sub(1),
                    b'>' if depth == 0 => return Ok(true),
                    _ => {}
                }
            }
            return self.err("unterminated DOCTYPE");
        } else {
            return Ok(false);
        }
        Ok(true)
    }

    fn document(mut self) -> Result<Document, XmlError> {
        let mut nodes: Vec<NodeData> = Vec::new();
        loop {
            self.skip_space();
            if !self.misc()? {
                break;
            }
        }
        if !self.starts("<") || self.i >= self.s.len() {
            return self.err("no root element");
        }
        // Open elements, innermost last.
        let mut open: Vec<usize> = Vec::new();
        loop {
            if open.is_empty() && !nodes.is_empty() {
                break;
            }
            if self.i >= self.s.len() {
                let tag = open.last().map(|&k| nodes[k].tag.clone()).unwrap_or_default();
                return self.err(format!("end of file inside <{tag}>"));
            }
            if self.misc()? {
                continue;
            }
            if self.starts("<![CDATA[") {
                self.advance(9);
                let body = self.until("]]>", "CDATA section")?;
                let Some(&k) = open.last() else { return self.err("CDATA outside the root element") };
                nodes[k].text.push_str(&String::from_utf8_lossy(body));
            } else if self.starts("</") {
                self.advance(2);
                let name = self.name()?;
                self.skip_space();
                if !self.starts(">") {
                    return self.err(format!("expected `>` after </{name}"));
                }
                self.advance(1);
                let Some(k) = open.pop() else { return self.err(format!("</{name}> closes no element")) };
                if nodes[k].tag != name {
                    return self.err(format!("</{name}> closes <{}> (opened at line {})", nodes[k].tag, nodes[k].line));
                }
            } else if self.starts("<") {
                if open.len() >= MAX_DEPTH {
                    return self.err(format!("nesting deeper than {MAX_DEPTH} levels"));
                }
                let line = self.line;
                self.advance(1);
                let tag = self.name()?;
                let attributes = self.attributes(&tag)?;
                let closed = if self.starts("/>") {
                    self.advance(2);
                    true
                } else if self.starts(">") {
                    self.advance(1);
                    false
                } else {
                    return self.err(format!("expected `>` or `/>` in <{tag}>"));
                };
                let id = nodes.len();
                let parent = open.last().copied();
                if let Some(p) = parent {
                    nodes[p].children.push(id);
                }
                nodes.push(NodeData { tag, attributes, text: String::new(), children: Vec::new(), parent, line });
                if !closed {
                    open.push(id);
                }
            } else {
                // Character data up to the next markup.
                let start = self.i;
                let k = self.s[start..].iter().position(|&b| b == b'<').unwrap_or(self.s.len() - start);
                self.advance(k);
                match open.last() {
                    Some(&p) => {
                        let t = self.decode(&self.s[start..start + k])?;
                        nodes[p].text.push_str(&t);
                    }
                    None => return self.err("text outside the root element"),
                }
            }
        }
        // Only comments, processing instructions and blanks may follow the root.
        loop {
            self.skip_space();
            if self.i >= self.s.len() {
                break;
            }
            if !self.misc()? {
                return self.err("content after the root element");
            }
        }
        Ok(Document { nodes })
    }

    fn attributes(&mut self, tag: &str) -> Result<Vec<(String, String)>, XmlError> {
        let mut out = Vec::new();
        loop {
            self.skip_space();
            if self.i >= self.s.len() {
                return self.err(format!("end of file inside <{tag}>"));
            }
            if self.starts(">") || self.starts("/>") {
                return Ok(out);
            }
            let key = self.name()?;
            self.skip_space();
            if !self.starts("=") {
                return self.err(format!("attribute `{key}` of <{tag}> has no value"));
            }
            self.advance(1);
            self.skip_space();
            let quote = match self.s.get(self.i) {
                Some(&q @ (b'"' | b'\'')) => q,
                _ => return self.err(format!("attribute `{key}` of <{tag}>: expected a quoted value")),
            };
            self.advance(1);
            let start = self.i;
            let Some(k) = self.s[start..].iter().position(|&b| b == quote) else {
                return self.err(format!("attribute `{key}` of <{tag}>: unterminated value"));
            };
            let value = self.decode(&self.s[start..start + k])?;
            self.advance(k + 1);
            out.push((key, value));
        }
    }

    /// Character data with entity and character references replaced.
    fn decode(&self, raw: &[u8]) -> Result<String, XmlError> {
        let raw = String::from_utf8_lossy(raw);
        if !raw.contains('&') {
            return Ok(raw.into_owned());
        }
        let mut out = String::with_capacity(raw.len());
        let mut rest: &str = &raw;
        while let Some(k) = rest.find('&') {
            out.push_str(&rest[..k]);
            rest = &rest[k + 1..];
            let Some(end) = rest.find(';').filter(|&e| e <= 12) else {
                return self.err("`&` that starts no entity (write `&amp;`)");
            };
            let ent = &rest[..end];
            let c = match ent {
                "lt" => Some('<'),
                "gt" => Some('>'),
                "amp" => Some('&'),
                "quot" => Some('"'),
                "apos" => Some('\''),
                _ => ent
                    .strip_prefix("#x")
                    .or_else(|| ent.strip_prefix("#X"))
                    .map(|h| u32::from_str_radix(h, 16))
                    .or_else(|| ent.strip_prefix('#').map(|d| d.parse::<u32>()))
                    .and_then(|r| r.ok())
                    .and_then(char::from_u32),
            };
            match c {
                Some(c) => out.push(c),
                None => return self.err(format!("unknown entity `&{ent};`")),
            }
            rest = &rest[end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }
}

/// The path of an element below `<Model>`: each step `Tag` or `Tag[name]`.
pub(crate) fn path_of(n: Node) -> String {
    let mut steps = Vec::new();
    let mut cur = Some(n);
    while let Some(e) = cur {
        if e.has_tag("Model") || e.has_tag("OpenSimDocument") {
            break;
        }
        let tag = e.tag();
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
pub fn elements<'d>(n: Node<'d>) -> impl Iterator<Item = Node<'d>> + 'd {
    n.elements()
}

/// The first child element called `tag`.
pub fn child<'d>(n: Node<'d>, tag: &str) -> Option<Node<'d>> {
    n.elements().find(|c| c.has_tag(tag))
}

/// The text of child `tag`, trimmed; `None` when the child is absent **or empty** (an empty
/// element stands for the property's default in OpenSim).
pub fn text<'d>(n: Node<'d>, tag: &str) -> Option<&'d str> {
    child(n, tag).map(|c| c.text().trim()).filter(|t| !t.is_empty())
}

/// The objects of a set: `<XSet><objects>…</objects></XSet>`.
pub fn objects<'d>(set: Option<Node<'d>>) -> Vec<Node<'d>> {
    match set.and_then(|s| child(s, "objects")) {
        Some(o) => o.elements().collect(),
        None => Vec::new(),
    }
}

/// The name attribute (empty when absent).
pub fn name<'d>(n: Node<'d>) -> &'d str {
    n.attribute("name").unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_what_opensim_reads() {
        let d = Document::parse(
            "\u{feff}<?xml version=\"1.0\"?>\n<!-- c --><A x='1' y=\"a&amp;b\"><!-- in --><B::C name=\"n\">t&lt;1<![CDATA[<x>]]></B::C>\n<D/><E></E></A><!-- end -->\n",
        )
        .unwrap();
        let a = d.root();
        assert_eq!(a.tag(), "A");
        assert_eq!(a.attribute("y"), Some("a&b"));
        let kids: Vec<&str> = a.elements().map(|e| e.tag()).collect();
        assert_eq!(kids, ["B::C", "D", "E"]);
        let b = a.elements().next().unwrap();
        assert_eq!(b.text(), "t<1<x>");
        assert_eq!(path_of(b), "A/B::C[n]");
        assert_eq!(text(a, "E"), None);
        assert_eq!(a.elements().nth(1).unwrap().line(), 3);
    }

    #[test]
    fn deep_nesting_is_an_error_with_the_line() {
        let depth = 20_000;
        let s = format!("<a>\n{}{}", "<b>".repeat(depth), "</b>".repeat(depth)) + "</a>";
        let e = Document::parse(&s).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.reason.contains(&format!("nesting deeper than {MAX_DEPTH} levels")), "{e}");
    }

    #[test]
    fn malformed_text_is_an_error_with_the_line() {
        assert_eq!(Document::parse("<a>\n<b></c></a>").unwrap_err().line, 2);
        assert!(Document::parse("<a><b></b>").unwrap_err().reason.contains("end of file inside <a>"));
        assert!(Document::parse("<a>x & y</a>").is_err());
        assert!(Document::parse("<a/><b/>").is_err());
        assert!(Document::parse("</a>").is_err());
        assert!(Document::parse("<![CDATA[x]]><a/>").is_err());
        assert!(Document::parse("<a b=\"1></a>").is_err());
        assert!(Document::parse("").is_err());
    }
}
